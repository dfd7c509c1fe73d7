/* Type and rate errors, each with the source line and a caret. */
surface type_errors(uniform float Kd = 1;)
{
    color c = point(1, 0, 0);
    Kd = u;
    float f = normalize(P);
    Ci = c * undefined_thing;
}
