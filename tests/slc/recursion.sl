float fact(float n) { return n <= 1 ? 1 : n * fact(n - 1); }
surface recursion() { Ci = fact(3); }
