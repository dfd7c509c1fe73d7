/* A warning (an unknown texture parameter) does not stop compilation. */
surface warning_only() { Ci = texture("map.tx", s, t, "sharpness", 2); }
