// The session a benchmark's renders share, as the renders of one `render`
// command do: shaders compiled once, lines kept between renders of one object.
#pragma once
#include "render/session.h"

namespace inkray::bench {

inline render::Session& session() {
    static render::Session s;
    return s;
}

}  // namespace inkray::bench
