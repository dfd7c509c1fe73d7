// trace() in an endless loop: each call counts its rays against the step budget.
surface traceloop() { float i; color c = 0; for (i = 0; i < 1e9; i += 1) c += trace(P, N); Ci = c; }
