/* Never leaves its loop: the VM's step budget stops it. */
surface stuck()
{
    float x = 0;
    while (x < 1) {
        x *= 1;
    }
    Ci = x;
}
