surface broken(float Kd = 1;)
{
    Ci = Kd * undefined_colour;
}
