/* Only shader sources are included (their lines may be quoted in messages). */
#include "/etc/passwd"
surface include_not_source() { Ci = 1; }
