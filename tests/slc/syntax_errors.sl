/* Three syntax errors: slc reports them all (panic-mode recovery) and exits 1. */
surface syntax_errors(float Kd = 1;)
{
    float a = 1 +;
    color c = (1, 2);
    Ci = Kd * Cs
    Oi = Os;
}
