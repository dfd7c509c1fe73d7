/* An include outside the shader's folder and the -I folders is refused. */
#include "../../bench/bench_roots.h"
surface include_outside() { Ci = 1; }
