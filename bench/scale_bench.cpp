// How inkray scales (issue 16): one scene, a 100k-triangle torus on a grid, at
// 100k, 1M and 10M triangles, flat (every copy its own mesh) and instanced (one
// master, ObjectInstance), at 1080p and 4K, 1 sample, the default surface; and
// the 1M flat scene at 4K under penink. Each configuration runs in a process of
// its own, so its peak RSS is its own. Printed per configuration:
//   <name>_build_ms   the scene to Embree (the BVH), as the render builds it;
//   <name>_trace_ms   Embree alone: primary and shadow rays of the frame;
//   <name>_render_ms  the render (tiles, shading, reconstruction);
//   <name>_rss_mb     peak resident memory of the process.
// And ms_per_mtri (build time per million flat triangles, at 10M),
// bytes_per_triangle (flat 10M against flat 1M: the memory each further
// triangle costs), trace_10m_over_100k, render_4k_over_1080p.
// Medians of --runs runs (default 1: the 10M scene takes a while), 2 threads.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "accel/embree_scene.h"
#include "render/renderer.h"
#include "bench_cli.h"
#include "bench_session.h"
#include "trace_only.h"

using namespace inkray;

namespace {

struct Config {
    std::string name;
    int copies;  // of the 100k-triangle torus
    bool instanced;
    int width, height;
    bool penink;
};

scene::SceneDesc sceneOf(const Config& c) {
    // One tessellated torus (its mesh is copied below), a camera above the grid.
    const int side = int(std::ceil(std::sqrt(double(c.copies))));
    const double extent = 4.0 * side;
    char head[1024];
    std::snprintf(head, sizeof head,
                  "Option \"inkray\" \"int tessellation\" [224]\nFormat %d %d 1\nPixelSamples 1 1\n"
                  "PixelFilter \"box\" 1 1\nProjection \"perspective\" \"fov\" [40]\nTranslate 0 0 %g\n"
                  "Rotate -50 1 0 0\nWorldBegin\nLightSource \"distantlight\" 1 \"from\" [2 4 -3] \"to\" [0 0 0] "
                  "\"string shadowname\" [\"raytrace\"]\n%s\nRotate 90 1 0 0\nTorus 1.2 0.45 0 360 360\nWorldEnd\n",
                  c.width, c.height, 1.5 * extent, c.penink ? "Surface \"penink\"" : "");
    scene::SceneDesc s;
    scene::SceneBuilder builder([&](scene::SceneDesc&& f) { s = std::move(f); });
    builder.parseString(head, "scale.rib");
    const scene::Mesh torus = s.meshes.at(0);
    s.meshes.clear();
    auto placeAt = [&](int k) {
        M44d t;
        t.setTranslation(Imath::V3d(4.0 * (k % side) - 2.0 * (side - 1), 0, 4.0 * (k / side) - 2.0 * (side - 1)));
        return t;
    };
    if (c.instanced) {
        scene::Mesh master = torus;
        const M44d toMaster = torus.objectToWorld.inverse();
        for (V3f& p : master.P) p = xformPoint(toMaster, p);
        for (V3f& n : master.N) n = normalizedOr(xformNormal(torus.objectToWorld, n), n);  // (inverse of the inverse)
        master.master = 0;
        s.meshes.push_back(master);
        s.masters.push_back({"torus", {0}});
        for (int k = 0; k < c.copies; ++k) s.instances.push_back({0, torus.objectToWorld * placeAt(k), {}});
    } else {
        for (int k = 0; k < c.copies; ++k) {
            scene::Mesh m = torus;
            const M44d t = placeAt(k);
            for (V3f& p : m.P) p = xformPoint(t, p);
            m.objectToWorld = m.objectToWorld * t;
            m.objectId = uint32_t(k + 1);
            s.meshes.push_back(std::move(m));
        }
    }
    return s;
}

// One configuration, in this (child) process: prints its figures.
void measure(const Config& c, int runs) {
    std::vector<double> build, trace, render;
    size_t triangles = 0;
    for (int r = 0; r < runs; ++r) {
        const scene::SceneDesc s = sceneOf(c);
        {
            // The render builds its own Embree scene (build_ms is its build).
            render::RenderSettings rs;
            rs.session = &bench::session();
            rs.threads = 2;
            render::Renderer renderer(s, rs);
            render::RenderStats st;
            renderer.render(&st);
            build.push_back(st.buildMs), render.push_back(st.renderMs);
            triangles = st.triangles;
        }
        // Then Embree alone on a scene of its own (the render's is gone: the peak
        // RSS is one scene's, not two).
        accel::EmbreeScene es(s);
        uint64_t hits = 0;
        trace.push_back(bench::traceOnly(s, es, 2, &hits));
    }
    struct rusage ru {};
    getrusage(RUSAGE_SELF, &ru);
    std::printf("%s_triangles=%zu\n%s_build_ms=%.1f\n%s_trace_ms=%.1f\n%s_render_ms=%.1f\n%s_rss_mb=%.1f\n",
                c.name.c_str(), triangles, c.name.c_str(), bench::median(build), c.name.c_str(), bench::median(trace),
                c.name.c_str(), bench::median(render), c.name.c_str(), double(ru.ru_maxrss) / 1024.0);
    std::fflush(stdout);
}

// Runs measure(c) in a child and parses its key=value lines.
std::map<std::string, double> inChild(const Config& c, int runs) {
    int fd[2];
    if (pipe(fd) != 0) throw std::runtime_error("pipe failed");
    std::fflush(stdout);
    const pid_t pid = fork();
    if (pid == 0) {
        close(fd[0]);
        dup2(fd[1], 1);
        try {
            measure(c, runs);
        } catch (const std::exception& e) {
            std::fprintf(stderr, "scale_bench: %s: %s\n", c.name.c_str(), e.what());
            std::fflush(stdout);
            _exit(1);
        }
        std::fflush(stdout);
        _exit(0);
    }
    close(fd[1]);
    std::string text;
    char buf[4096];
    for (ssize_t n; (n = read(fd[0], buf, sizeof buf)) > 0;) text.append(buf, size_t(n));
    close(fd[0]);
    int status = 0;
    waitpid(pid, &status, 0);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) throw std::runtime_error(c.name + " failed");
    std::fputs(text.c_str(), stdout);
    std::map<std::string, double> out;
    size_t at = 0;
    while (at < text.size()) {
        const size_t end = text.find('\n', at), eq = text.find('=', at);
        if (eq != std::string::npos && eq < end) out[text.substr(at, eq - at)] = std::atof(text.c_str() + eq + 1);
        at = end == std::string::npos ? text.size() : end + 1;
    }
    return out;
}

}  // namespace

int main(int argc, char** argv) try {
    bench::Cli cli("scale_bench", "Time and memory at 100k, 1M and 10M triangles, flat and instanced, 1080p and 4K", 1);
    bool small = false;
    cli.app().add_flag("--small", small, "only the 100k and 1M scenes (a quick look)");
    cli.parse(argc, argv);
    std::vector<Config> configs = {{"flat_100k", 1, false, 1920, 1080, false},
                                   {"flat_1m", 10, false, 1920, 1080, false},
                                   {"inst_1m", 10, true, 1920, 1080, false},
                                   {"flat_1m_4k", 10, false, 3840, 2160, false},
                                   {"penink_1m_4k", 10, false, 3840, 2160, true}};
    if (!small) {
        configs.push_back({"flat_10m", 100, false, 1920, 1080, false});
        configs.push_back({"inst_10m", 100, true, 1920, 1080, false});
    }
    std::map<std::string, double> all;
    for (const Config& c : configs)
        for (auto& kv : inChild(c, cli.runs())) all[kv.first] = kv.second;
    std::printf("render_4k_over_1080p=%.2f\n", all["flat_1m_4k_render_ms"] / std::max(all["flat_1m_render_ms"], 1e-9));
    if (!small) {
        std::printf("ms_per_mtri=%.1f\n", all["flat_10m_build_ms"] / (all["flat_10m_triangles"] / 1e6));
        std::printf("bytes_per_triangle=%.1f\n", (all["flat_10m_rss_mb"] - all["flat_1m_rss_mb"]) * 1024 * 1024 /
                                                     std::max(all["flat_10m_triangles"] - all["flat_1m_triangles"], 1.0));
        std::printf("trace_10m_over_100k=%.2f\n", all["flat_10m_trace_ms"] / std::max(all["flat_100k_trace_ms"], 1e-9));
        std::printf("inst_10m_rss_mb_over_flat=%.3f\n", all["inst_10m_rss_mb"] / std::max(all["flat_10m_rss_mb"], 1e-9));
    }
    return 0;
} catch (const std::exception& e) {
    return bench::reportError("scale_bench", e);
}
