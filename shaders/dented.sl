/* dented: dents from turbulence, as in the RenderMan Companion, as a bump. */
#include "inkray/patterns.h"

displacement dented(float Km = 0.02; float frequency = 3; float octaves = 4;)
{
    point PP = transform("shader", P) * frequency;
    float fw = filterwidth(xcomp(PP));
    float magnitude = pow(turbulence(PP, fw, octaves), 3);
    P -= Km * magnitude * normalize(N);
    N = calculatenormal(P);
}
