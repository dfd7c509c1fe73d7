/* outline: the edge-buffer AOV on its own: R = facing ratio, G = depth between
 * near and far, B = a value per object from `objectid` (write the AOV with
 * Display "+f.exr" "openexr" "edge"). The beauty is plain diffuse. */
surface outline(float near = 0; float far = 20; float objectid = 0; output varying color edge = 0;)
{
    normal Nf = faceforward(normalize(N), I);
    float facing = abs(normalize(N) . normalize(I));
    point Pc = transform("camera", P);
    float depthn = clamp((zcomp(Pc) - near) / (far - near), 0, 1);
    edge = color(facing, depthn, cellnoise(objectid + 0.5));
    Oi = Os;
    Ci = Os * Cs * diffuse(Nf);
}
