#include "no/such/header.h"
surface missing_include() { Ci = Cs; }
