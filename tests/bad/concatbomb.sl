// concat() of a string with itself in a loop: it doubles each time.
surface concatbomb() { float i; uniform string s = "ab"; for (i = 0; i < 100; i += 1) s = concat(s, s); Ci = 1; }
