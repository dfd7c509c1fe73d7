#include "live/live.h"

#include "live/http.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/inotify.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cctype>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>
#include <vector>

#include "accel/embree_scene.h"
#include "live/sketch.h"
#include "output/color.h"
#include "output/image_io.h"
#include "render/frames.h"
#include "render/renderer.h"
#include "scene/scene_builder.h"
#include "shading/sl_shading.h"
#include "util/diagnostics.h"

namespace inkray::live {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

// ---------------------------------------------------------------- stop signals

std::atomic<bool> gStop{false};
int gWakePipe[2] = {-1, -1};

void onSignal(int) {
    gStop = true;
    if (gWakePipe[1] >= 0) {
        const char c = 1;
        [[maybe_unused]] ssize_t n = write(gWakePipe[1], &c, 1);
    }
}

// ---------------------------------------------------------------- shared state

// What the page shows; every change bumps `revision` and wakes the listeners.
struct State {
    std::mutex mutex;
    std::condition_variable changed;
    uint64_t revision = 0;
    uint64_t imageVersion = 0;  // bumped when a new PNG is in place
    std::string status = "starting";
    int progress = 0;
    std::vector<std::string> errors;  // of the last render
    std::string pngPath;
    int width = 0, height = 0;        // the frame's full resolution (sketch points are sent in it)
    int sketches = 0;                 // curves in the scene's sketch file

    void update(const std::function<void(State&)>& f) {
        {
            std::lock_guard<std::mutex> lock(mutex);
            f(*this);
            ++revision;
        }
        changed.notify_all();
    }
};

std::string jsonString(const std::string& s) {
    std::string o = "\"";
    for (unsigned char c : s) {
        if (c == '"' || c == '\\')
            o += '\\', o += char(c);
        else if (c == '\n')
            o += "\\n";
        else if (c < 0x20) {
            char b[8];
            std::snprintf(b, sizeof b, "\\u%04x", c);
            o += b;
        } else
            o += char(c);
    }
    return o + "\"";
}

std::string stateJson(State& s) {
    std::ostringstream j;
    j << "{\"revision\":" << s.revision << ",\"image\":" << s.imageVersion
      << ",\"status\":" << jsonString(s.status) << ",\"progress\":" << s.progress
      << ",\"width\":" << s.width << ",\"height\":" << s.height << ",\"sketches\":" << s.sketches
      << ",\"errors\":[";
    for (size_t i = 0; i < s.errors.size(); ++i) j << (i ? "," : "") << jsonString(s.errors[i]);
    j << "]}";
    return j.str();
}

// ---------------------------------------------------------------- file watching

// Watches the folders of a set of files with inotify; `dirty` is set when one of
// the files is written, created, moved in or removed (editors that save by writing
// a new file and renaming it over the old one are seen as a move).
class Watcher {
  public:
    Watcher() { fd_ = inotify_init1(IN_NONBLOCK | IN_CLOEXEC); }
    ~Watcher() {
        if (fd_ >= 0) close(fd_);
    }
    bool ok() const { return fd_ >= 0; }

    void setFiles(const std::set<std::string>& files) {
        std::lock_guard<std::mutex> lock(mutex_);
        files_.clear();
        for (const std::string& f : files) {
            std::error_code ec;
            fs::path p = fs::absolute(f, ec);
            p = p.lexically_normal();
            files_.insert(p.string());
            const std::string dir = p.parent_path().string();
            if (dirs_.count(dir)) continue;
            const int wd = inotify_add_watch(
                fd_, dir.c_str(), IN_CLOSE_WRITE | IN_MOVED_TO | IN_CREATE | IN_DELETE | IN_MODIFY);
            if (wd >= 0) dirs_[dir] = wd, byWd_[wd] = dir;
        }
    }
    size_t fileCount() {
        std::lock_guard<std::mutex> lock(mutex_);
        return files_.size();
    }
    // Reads pending events; true if one touched a watched file.
    bool drain() {
        bool hit = false;
        alignas(inotify_event) char buf[16384];
        for (;;) {
            const ssize_t n = read(fd_, buf, sizeof buf);
            if (n <= 0) break;
            for (ssize_t off = 0; off < n;) {
                const auto* e = reinterpret_cast<const inotify_event*>(buf + off);
                off += ssize_t(sizeof(inotify_event) + e->len);
                if (!e->len) continue;
                std::lock_guard<std::mutex> lock(mutex_);
                auto it = byWd_.find(e->wd);
                if (it == byWd_.end()) continue;
                const std::string path = (fs::path(it->second) / e->name).string();
                if (files_.count(path)) hit = true;
            }
        }
        return hit;
    }
    int fd() const { return fd_; }

  private:
    int fd_ = -1;
    std::mutex mutex_;
    std::set<std::string> files_;
    std::map<std::string, int> dirs_;
    std::map<int, std::string> byWd_;
};

// ---------------------------------------------------------------- the page

const char* kPage = R"(<!doctype html>
<html><head><meta charset="utf-8"><title>inkray live</title>
<style>
body { font: 14px system-ui, sans-serif; margin: 1.5em; background: #f4f1ea; color: #222; }
#status { margin: 0.5em 0; }
#errors { background: #fff0f0; color: #900; border: 1px solid #d99; padding: 0.8em; white-space: pre-wrap; }
#frame { position: relative; display: inline-block; max-width: 100%; }
img { max-width: 100%; border: 1px solid #ccc; background: white; display: block; }
#overlay { position: absolute; left: 0; top: 0; width: 100%; height: 100%; pointer-events: none; }
#tools button.on { background: #333; color: white; }
</style></head>
<body>
<h1>inkray live</h1>
<div id="tools">sketch:
  <button id="axis">axis</button> <button id="roi">region of interest</button> <button id="undo">undo</button>
  <span id="sketchinfo"></span></div>
<div id="status">connecting</div>
<pre id="errors" hidden></pre>
<div id="frame"><img id="image" alt="latest render" draggable="false"><canvas id="overlay"></canvas></div>
<script>
let shown = -1, size = [0, 0], mode = null, stroke = null;
const img = document.getElementById('image'), overlay = document.getElementById('overlay');
const events = new EventSource('/events');
events.onmessage = (e) => {
  const s = JSON.parse(e.data);
  document.getElementById('status').textContent = s.status + (s.progress < 100 ? ' ' + s.progress + '%' : '');
  document.body.dataset.revision = s.revision;
  size = [s.width, s.height];
  document.getElementById('sketchinfo').textContent = s.sketches ? s.sketches + ' curves' : '';
  if (s.image > 0 && s.image !== shown) {
    shown = s.image;
    img.src = '/image.png?v=' + s.image;
    img.dataset.version = s.image;
  }
  const err = document.getElementById('errors');
  err.textContent = s.errors.join('\n');
  err.hidden = s.errors.length === 0;
};
events.onerror = () => { document.getElementById('status').textContent = 'disconnected'; };
// Sketching: choose a kind, then draw over the image with the pointer.
function setMode(m) {
  mode = mode === m ? null : m;
  for (const id of ['axis', 'roi']) document.getElementById(id).classList.toggle('on', mode === id);
  document.body.dataset.mode = mode || '';
}
document.getElementById('axis').onclick = () => setMode('axis');
document.getElementById('roi').onclick = () => setMode('roi');
document.getElementById('undo').onclick = () => post('/undo', {});
function post(url, body) {
  return fetch(url, {method: 'POST', headers: {'Content-Type': 'application/json'}, body: JSON.stringify(body)})
    .then(r => r.json()).then(j => {
      document.body.dataset.sketchReply = JSON.stringify(j);
      if (!j.ok) document.getElementById('sketchinfo').textContent = j.error;
    });
}
function toFrame(e) {  // pointer position in the frame's full-resolution pixels
  const r = img.getBoundingClientRect();
  return [(e.clientX - r.left) / r.width * size[0], (e.clientY - r.top) / r.height * size[1]];
}
function redraw() {
  const r = img.getBoundingClientRect();
  overlay.width = r.width, overlay.height = r.height;
  const g = overlay.getContext('2d');
  g.clearRect(0, 0, r.width, r.height);
  if (!stroke || stroke.length < 2) return;
  g.strokeStyle = mode === 'roi' ? '#c22' : '#22c', g.lineWidth = 2;
  g.beginPath();
  stroke.forEach((p, i) => { const x = p[0] / size[0] * r.width, y = p[1] / size[1] * r.height; i ? g.lineTo(x, y) : g.moveTo(x, y); });
  g.stroke();
}
img.addEventListener('pointerdown', (e) => {
  if (!mode || !size[0]) return;
  e.preventDefault();
  img.setPointerCapture(e.pointerId);
  stroke = [toFrame(e)];
});
img.addEventListener('pointermove', (e) => { if (stroke) { stroke.push(toFrame(e)); redraw(); } });
img.addEventListener('pointerup', (e) => {
  if (!stroke) return;
  stroke.push(toFrame(e));
  const points = [].concat(...stroke);
  const kind = mode;
  stroke = null;
  redraw();
  document.body.dataset.sketchSent = String(Date.now());
  post('/sketch', {kind: kind, points: points});
});
</script>
</body></html>
)";

// Answers a POST (the sketch requests): HTTP status and a JSON body.
using PostHandler = std::function<std::pair<int, std::string>(const std::string& route, const std::string& body)>;

class Server {
  public:
    Server(State& state, int port, PostHandler post) : state_(state), post_(std::move(post)), port_(port) {
        fd_ = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
        if (fd_ < 0)
            throw InkrayError(
                kExitIO, "--serve: cannot open a socket: " + std::string(std::strerror(errno)));
        const int one = 1;
        setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
        sockaddr_in a{};
        a.sin_family = AF_INET;
        a.sin_port = htons(uint16_t(port));
        a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);  // localhost only
        if (bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || listen(fd_, 16) != 0) {
            const std::string why = std::strerror(errno);
            close(fd_);
            throw InkrayError(kExitIO, "--serve " + std::to_string(port) +
                                           ": cannot listen on 127.0.0.1: " + why);
        }
        thread_ = std::thread([this] { acceptLoop(); });
    }
    ~Server() {
        stop_ = true;
        state_.changed.notify_all();
        if (thread_.joinable()) thread_.join();
        for (Client& c : clients_) c.thread.join();
        close(fd_);
    }

  private:
    void acceptLoop() {
        while (!stop_ && !gStop) {
            // Join the connections that are done (a page fetches an image per change).
            for (auto it = clients_.begin(); it != clients_.end();) {
                if (it->done->load()) {
                    it->thread.join();
                    it = clients_.erase(it);
                } else {
                    ++it;
                }
            }
            pollfd p{fd_, POLLIN, 0};
            if (poll(&p, 1, 100) <= 0) continue;
            const int c = accept4(fd_, nullptr, nullptr, SOCK_CLOEXEC);
            if (c < 0) continue;
            // A thread per client, at most kMaxClients of them (each /events client
            // keeps one): beyond, 503 at once, so many clients cannot exhaust threads
            // or address space.
            if (clients_.size() >= kMaxClients) {
                busy(c);
                continue;
            }
            auto done = std::make_shared<std::atomic<bool>>(false);
            try {
                clients_.push_back({std::thread([this, c, done] {
                                        serve(c);
                                        *done = true;
                                    }),
                                    done});
            } catch (const std::system_error&) {  // no thread to be had
                busy(c);
            }
        }
    }
    static constexpr size_t kMaxClients = 64;
    static void busy(int c) {
        const timeval t{0, 200000};  // a client that does not read cannot hold the loop
        setsockopt(c, SOL_SOCKET, SO_SNDTIMEO, &t, sizeof t);
        reply(c, "503 Service Unavailable", "text/plain", "too many clients\n");
        close(c);
    }
    static bool sendAll(int fd, const std::string& s) {
        size_t off = 0;
        while (off < s.size()) {
            const ssize_t n = send(fd, s.data() + off, s.size() - off, MSG_NOSIGNAL);
            if (n <= 0) return false;
            off += size_t(n);
        }
        return true;
    }
    // Idle clients are let go: the headers must arrive within kHeaderSeconds and a
    // body within kBodySeconds (a slow sender cannot hold one of the 64 threads),
    // and a send that waits kSendSeconds for a client that does not read fails.
    static constexpr int kHeaderSeconds = 10, kBodySeconds = 30, kSendSeconds = 10;
    static int msLeft(std::chrono::steady_clock::time_point deadline) {
        const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
        return int(std::clamp<long long>(ms.count(), 0, 1000));
    }
    void serve(int c) {
        const timeval sendLimit{kSendSeconds, 0};
        setsockopt(c, SOL_SOCKET, SO_SNDTIMEO, &sendLimit, sizeof sendLimit);
        // The request line is enough: GET <path> HTTP/1.x.
        std::string req;
        char buf[2048];
        const auto headerDeadline = std::chrono::steady_clock::now() + std::chrono::seconds(kHeaderSeconds);
        while (req.find("\r\n\r\n") == std::string::npos && req.size() < 16384 && !stop_) {
            pollfd p{c, POLLIN, 0};
            const int wait = msLeft(headerDeadline);
            if (wait <= 0 || poll(&p, 1, wait) <= 0) break;
            const ssize_t n = recv(c, buf, sizeof buf, 0);
            if (n <= 0) break;
            req.append(buf, size_t(n));
        }
        const HttpRequest hr = parseHttpRequest(req, port_);
        const bool isPost = hr.method == HttpRequest::Method::Post, isHead = hr.method == HttpRequest::Method::Head;
        const std::string& route = hr.route;
        if (!hr.headersComplete) {  // too slow, too long, or the client went away
            reply(c, "400 Bad Request", "text/plain", "the request's headers did not end\n");
            close(c);
            return;
        }
        if (!hr.hostAllowed) {
            reply(c, "421 Misdirected Request", "text/plain", "this server answers only to 127.0.0.1:" + std::to_string(port_) + "\n");
            close(c);
            return;
        }
        if (isHead) {
            // HEAD: the headers GET would send, no body (no event stream).
            if (route == "/events") {
                reply(c, "200 OK", "text/event-stream", "", true);
                close(c);
                return;
            }
        }
        if (isPost) {
            // The body: Content-Length bytes after the headers (at most 1 MiB).
            if (!hr.headersComplete || hr.contentLength > (1u << 20)) {
                reply(c, "413 Payload Too Large", "application/json", "{\"ok\":false,\"error\":\"request too large\"}");
                close(c);
                return;
            }
            const size_t length = size_t(hr.contentLength);
            std::string body = req.substr(hr.bodyStart);
            const auto bodyDeadline = std::chrono::steady_clock::now() + std::chrono::seconds(kBodySeconds);
            while (body.size() < length && !stop_) {
                pollfd p{c, POLLIN, 0};
                const int wait = msLeft(bodyDeadline);
                if (wait <= 0 || poll(&p, 1, wait) <= 0) break;
                const ssize_t n = recv(c, buf, sizeof buf, 0);
                if (n <= 0) break;
                body.append(buf, size_t(n));
            }
            body.resize(std::min(body.size(), length));
            if (post_ && (route == "/sketch" || route == "/undo")) {
                const auto [code, json] = post_(route, body);
                reply(c, code == 200 ? "200 OK" : "400 Bad Request", "application/json", json);
            } else {
                reply(c, "404 Not Found", "text/plain", "not found\n");
            }
            close(c);
            return;
        }
        if (route == "/") {
            reply(c, "200 OK", "text/html; charset=utf-8", kPage, isHead);
        } else if (route == "/state") {
            std::string body;
            {
                std::lock_guard<std::mutex> lock(state_.mutex);
                body = stateJson(state_);
            }
            reply(c, "200 OK", "application/json", body, isHead);
        } else if (route == "/image.png") {
            std::string file;
            {
                std::lock_guard<std::mutex> lock(state_.mutex);
                file = state_.pngPath;
            }
            std::ifstream in(file, std::ios::binary);
            std::stringstream ss;
            ss << in.rdbuf();
            if (file.empty() || !in)
                reply(c, "404 Not Found", "text/plain", "no image yet\n", isHead);
            else
                reply(c, "200 OK", "image/png", ss.str(), isHead);
        } else if (route == "/events") {
            events(c);
        } else {
            reply(c, "404 Not Found", "text/plain", "not found\n", isHead);
        }
        close(c);
    }
    static void reply(int c, const char* status, const char* type, const std::string& body, bool headOnly = false) {
        std::ostringstream h;
        h << "HTTP/1.1 " << status << "\r\nContent-Type: " << type
          << "\r\nContent-Length: " << body.size()
          << "\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n";
        if (sendAll(c, h.str()) && !headOnly) sendAll(c, body);
    }
    // Server-sent events: the state now, then at every change (a comment every
    // 10 s keeps the connection alive).
    void events(int c) {
        if (!sendAll(
                c,
                "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\n"
                "Connection: keep-alive\r\n\r\n"))
            return;
        uint64_t seen = ~uint64_t(0);
        while (!stop_ && !gStop) {
            std::string msg;
            {
                std::unique_lock<std::mutex> lock(state_.mutex);
                state_.changed.wait_for(lock, std::chrono::seconds(10),
                                        [&] { return stop_ || gStop || state_.revision != seen; });
                if (stop_ || gStop) break;
                if (state_.revision == seen)
                    msg = ": keep-alive\n\n";
                else
                    seen = state_.revision, msg = "data: " + stateJson(state_) + "\n\n";
            }
            if (!sendAll(c, msg)) break;
        }
    }

    State& state_;
    PostHandler post_;
    int port_ = 0;
    int fd_ = -1;
    std::atomic<bool> stop_{false};
    std::thread thread_;
    struct Client {
        std::thread thread;
        std::shared_ptr<std::atomic<bool>> done;
    };
    std::list<Client> clients_;  // all joined by the end: no stray threads
};

// ---------------------------------------------------------------- one render

struct Built {
    bool ok = false;
    scene::SceneDesc scene;
};

// The first frame of the file (a scene error is reported, ok stays false).
Built build(const std::string& path, const render::JobOptions& o, render::Session& session) {
    Built b;
    scene::BuilderOptions bo;
    bo.allowRunProgram = o.allowProcedurals;
    bo.extraRoots = o.extraRoots;
    bo.meshes = &session.meshes;
    bo.diagnostics = &session.diagnostics;
    bool have = false;
    scene::SceneBuilder builder(
        [&](scene::SceneDesc&& s) {
            if (have) return;
            b.scene = std::move(s);
            have = true;
        },
        bo);
    try {
        builder.parseFile(path);
    } catch (const InkrayError& e) {
        if (!have) {
            session.diagnostics.formatted(e.formatted(), true);
            return b;
        }
    }
    b.ok = have;
    if (!have) session.diagnostics.error(SourceLoc::inFile(path), "no frame to render");
    return b;
}

}  // namespace

int runLive(const std::string& scenePath, const LiveOptions& lo, render::Session& session) {
    const render::JobOptions& o = lo.job;
    // A scene that is not there at the start is an error, as for one render (later,
    // while an editor replaces it, it may be missing for a moment).
    if (FILE* f = std::fopen(scenePath.c_str(), "rb"))
        std::fclose(f);
    else
        ioError("cannot open '" + scenePath + "': " + std::strerror(errno));
    gStop = false;
    render::applyThreadCount(o.threads);
    // What can fail (colour config, inotify, the port) before anything is changed.
    output::ColorManager color(o.ocioConfig);
    State state;
    Watcher watcher;
    if (!watcher.ok()) throw InkrayError(kExitIO, "--watch: inotify is not available");
    // Sketch requests (docs/contouring.md "Sketching"): the curve cast onto the
    // scene as the last render framed it (its own session: the renders' caches are
    // the render loop's), written into the sketch file; the watcher then sees the
    // file change and renders again.
    const std::string sketchFile = sketchPath(scenePath);
    std::mutex sketchMutex;
    render::Session sketchSession;
    auto onPost = [&](const std::string& route, const std::string& body) -> std::pair<int, std::string> {
        std::lock_guard<std::mutex> lock(sketchMutex);
        auto fail = [](const std::string& why) {
            return std::pair<int, std::string>(400, "{\"ok\":false,\"error\":" + jsonString(why) + "}");
        };
        try {
            std::vector<SketchCurve> curves = readSketches(sketchFile);
            if (route == "/undo") {
                if (curves.empty()) return fail("nothing to undo");
                curves.pop_back();
            } else {
                std::string kind, error;
                std::vector<V2f> raster;
                if (!parseSketchRequest(body, kind, raster, error)) return fail(error);
                if (!fs::exists(sketchFile)) writeSketches(sketchFile, {});
                Built b = build(scenePath, o, sketchSession);
                if (!b.ok) return fail("the scene does not parse; fix it first");
                render::applyOverrides(o, b.scene);
                const std::vector<V3f> world = castStroke(b.scene, raster, kind == "roi");
                if (world.size() < 3) return fail("the curve does not cross any object");
                curves.push_back({kind, world});
            }
            writeSketches(sketchFile, curves);
            state.update([&](State& st) { st.sketches = int(curves.size()); });
            return {200, "{\"ok\":true,\"curves\":" + std::to_string(curves.size()) + ",\"file\":" +
                             jsonString(sketchFile) + "}"};
        } catch (const InkrayError& e) {
            return fail(e.what());
        }
    };
    std::unique_ptr<Server> server;
    if (lo.port > 0) server = std::make_unique<Server>(state, lo.port, onPost);
    // A scene that reads its sketch file gets an empty one to start from, so that it
    // renders before the first curve is drawn.
    if (server && !fs::exists(sketchFile)) {
        std::ifstream in(scenePath);
        std::stringstream text;
        text << in.rdbuf();
        if (text.str().find(fs::path(sketchFile).filename().string()) != std::string::npos) writeSketches(sketchFile, {});
    }
    state.update([&](State& st) { st.sketches = int(readSketches(sketchFile).size()); });
    if (pipe2(gWakePipe, O_CLOEXEC | O_NONBLOCK) != 0)
        throw InkrayError(kExitIO, "--watch: cannot make a pipe");
    struct sigaction sa {};
    sa.sa_handler = onSignal;
    sigemptyset(&sa.sa_mask);
    struct sigaction oldInt {
    }, oldTerm{};
    sigaction(SIGINT, &sa, &oldInt);
    sigaction(SIGTERM, &sa, &oldTerm);
    session.shaders.setKeepLastGood(true);
    const fs::path scratch =
        fs::temp_directory_path() / ("inkray-live-" + std::to_string(getpid()));
    fs::create_directories(scratch);
    if (server) {
        std::printf("live: http://127.0.0.1:%d/\n", lo.port);
        std::fflush(stdout);
    }
    // Errors of the current render, for the page.
    std::vector<std::string> errors;
    std::mutex errorsMutex;
    session.diagnostics.setListener([&](const std::string& text, bool isError) {
        if (!isError) return;
        std::lock_guard<std::mutex> lock(errorsMutex);
        // Both passes report the same compile errors: keep one of each.
        if (std::find(errors.begin(), errors.end(), text) == errors.end()) errors.push_back(text);
    });

    std::atomic<bool> cancel{false};
    if (o.bvhCache && !session.geometry)  // unchanged meshes keep their BVH
        session.geometry = std::make_shared<accel::GeometryCache>();
    std::atomic<bool> dirty{false};
    // The watcher thread: sets dirty (and cancels a render in progress) on a change.
    std::thread watchThread([&] {
        while (!gStop) {
            pollfd p[2] = {{watcher.fd(), POLLIN, 0}, {gWakePipe[0], POLLIN, 0}};
            if (poll(p, 2, 200) <= 0) continue;
            if (p[1].revents) break;
            if (watcher.drain()) {
                dirty = true;
                cancel = true;
                state.changed.notify_all();
            }
        }
    });

    int renders = 0;
    uint64_t imageVersion = 0;
    std::set<std::string> deps = {scenePath};
    if (server) deps.insert(sketchFile);  // (watched even before a scene reads it)
    while (!gStop) {
        dirty = false;
        cancel = false;
        {
            std::lock_guard<std::mutex> lock(errorsMutex);
            errors.clear();
        }
        session.diagnostics.forgetRepeats();
        shading::refreshTextures();  // edited textures are read again
        const auto t0 = Clock::now();
        state.update([](State& s) { s.status = "compiling", s.progress = 0; });
        Built b = build(scenePath, o, session);
        bool finished = false;
        if (b.ok) {
            deps.insert(b.scene.inputFiles.begin(), b.scene.inputFiles.end());
            scene::SceneDesc& sc = b.scene;
            render::applyOverrides(o, sc);
            state.update([&](State& st) { st.width = sc.options.xres, st.height = sc.options.yres; });
            const int f = sc.options.frame;
            // Pass 1: a quarter of the resolution, one sample, for the page only.
            for (int pass = 0; pass < 2 && !cancel && !gStop; ++pass) {
                scene::SceneDesc s = sc;
                render::RenderSettings rs;
                rs.threads = o.threads;
                rs.cancel = &cancel;
                rs.session = &session;
                rs.mainOutput = render::frameFileName(o.output, f);
                if (pass == 0) {
                    const int d = std::max(1, lo.previewDivisor);
                    s.options.xres = std::max(1, s.options.xres / d),
                    s.options.yres = std::max(1, s.options.yres / d);
                    rs.samplesOverride = 1;
                } else {
                    rs.samplesOverride = o.samples;
                }
                rs.progress = [&, pass](int p) {
                    state.update([&](State& st) {
                        st.progress = p, st.status = pass ? "rendering" : "preview";
                    });
                };
                std::vector<output::Image> images;
                render::RenderStats stats;
                std::vector<std::string> shaderFiles;
                try {
                    render::Renderer r(s, rs);
                    images = r.render(&stats);
                    shaderFiles = r.shaderFiles();
                    if (images.empty()) break;  // cancelled: a newer change is waiting
                    const render::AovTable& aovs = r.aovs();
                    // The page's PNG (display-transformed), renamed into place.
                    size_t main = 0;
                    for (size_t i = 0; i < aovs.files.size(); ++i)
                        if (aovs.files[i].isMain) main = i;
                    const std::string png =
                        (scratch / ("image" + std::to_string(imageVersion + 1) + ".png")).string();
                    output::writeImage(png, images[main], color);
                    ++imageVersion;
                    const std::string old = state.pngPath;
                    state.update(
                        [&](State& st) { st.pngPath = png, st.imageVersion = imageVersion; });
                    if (!old.empty()) fs::remove(old);
                    if (pass == 1) {
                        render::refuseOutputsOutsideRoots(s, aovs, !rs.mainOutput.empty());
                        for (size_t i = 0; i < images.size(); ++i)
                            if (aovs.files[i].type != "null")
                                output::writeImage(aovs.files[i].path, images[i], color);
                        if (!o.preview.empty())
                            output::writeImage(render::frameFileName(o.preview, f), images[main],
                                               color);
                        finished = true;
                    }
                } catch (const InkrayError& e) {
                    session.diagnostics.formatted(e.formatted(), true);
                    break;
                }
                deps.insert(shaderFiles.begin(), shaderFiles.end());
                for (const std::string& t : session.shaders.texturesUsed()) deps.insert(t);
            }
            if (!sc.options.penink.paperTexture.empty())
                deps.insert(sc.options.penink.paperTexture);
        }
        watcher.setFiles(deps);
        if (finished) ++renders;
        std::vector<std::string> errs;
        {
            std::lock_guard<std::mutex> lock(errorsMutex);
            errs = errors;
        }
        const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
        state.update([&](State& st) {
            st.errors = errs;
            st.progress = 100;
            st.status = !errs.empty() ? (finished ? "rendered with errors"
                                                  : "errors (showing the last image)")
                        : finished    ? "up to date"
                                      : "interrupted";
        });
        std::printf(
            "live: %s in %.2f s; watching %zu files\n",
            finished ? (errs.empty() ? "rendered" : "rendered with errors") : "not rendered",
            ms / 1000, watcher.fileCount());
        std::fflush(stdout);
        if (lo.maxRenders > 0 && renders >= lo.maxRenders) break;
        // Wait for a change, then for the files to settle (editors write in steps).
        while (!gStop && !dirty) {
            std::unique_lock<std::mutex> lock(state.mutex);
            state.changed.wait_for(lock, std::chrono::milliseconds(200));
        }
        while (!gStop && dirty) {
            dirty = false;
            std::this_thread::sleep_for(std::chrono::milliseconds(lo.debounceMs));
        }
    }
    gStop = true;
    onSignal(0);  // wake the threads
    watchThread.join();
    server.reset();
    session.diagnostics.setListener(nullptr);
    session.shaders.setKeepLastGood(false);
    sigaction(SIGINT, &oldInt, nullptr);
    sigaction(SIGTERM, &oldTerm, nullptr);
    close(gWakePipe[0]), close(gWakePipe[1]);
    gWakePipe[0] = gWakePipe[1] = -1;
    std::error_code ec;
    fs::remove_all(scratch, ec);
    std::printf("live: stopped\n");
    std::fflush(stdout);
    return 0;
}

}  // namespace inkray::live
