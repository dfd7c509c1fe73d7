#!/usr/bin/env python3
"""End-to-end test of `render --watch --serve` in headless Chromium (issue 6).

Drives Debian's chromium through chromedriver's WebDriver HTTP API (standard
library only). A scene with one shader renders; then, with the page open and never
reloaded:
  1. the shader is edited (saved by writing a new file and renaming it over the
     old one, as many editors do): the page's image changes;
  2. the shader is broken: the page shows the error (file:line:col) and keeps the
     last good image;
  3. the shader is fixed: the error goes away and the image changes again.
Then Ctrl-C (SIGINT) stops the renderer: exit code 0, no half-written files.

usage: live_test.py RENDER OUTDIR [--screenshot FILE]
"""
import base64
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from webdriver import free_port, http  # noqa: E402

RENDER, OUT = sys.argv[1], sys.argv[2]
SHOT = sys.argv[sys.argv.index("--screenshot") + 1] if "--screenshot" in sys.argv else None

SHADER = """#include "shade.h"
surface tint(color c = color(%s); float gain = 1) {
    Oi = Os;
    Ci = Os * c * gain * SHADE;
}
"""
HEADER = "#define SHADE (0.35 + 0.65 * max(0, normalize(N) . normalize(-I)))\n"
SCENE = """Format 240 160 1
Option "searchpath" "string shader" [".:&"]
PixelSamples 2 2
Projection "perspective" "fov" [40]
Display "out.exr" "openexr" "rgba"
Translate 0 0 4
WorldBegin
  Surface "tint" "float gain" [GAIN]
  Sphere 1 -1 1 360
WorldEnd
"""


def save_shader(path, color):
    # Write a new file and rename it over the old one (an editor's safe save).
    tmp = path + ".new"
    with open(tmp, "w") as f:
        f.write(SHADER % color if color else "surface tint( {\n  Ci = ;\n}\n")
    os.replace(tmp, path)


failures = []


def check(cond, what):
    print(("ok: " if cond else "FAIL: ") + what, flush=True)
    if not cond:
        failures.append(what)


def wait_for(pred, what, timeout=30):
    end = time.time() + timeout
    last = None
    while time.time() < end:
        last = pred()
        if last:
            return last
        time.sleep(0.2)
    check(False, what + " (timed out)")
    return None


shutil.rmtree(OUT, ignore_errors=True)
os.makedirs(OUT)
os.chdir(OUT)
def save_scene(gain):
    with open("scene.rib.new", "w") as f:
        f.write(SCENE.replace("GAIN", str(gain)))
    os.replace("scene.rib.new", "scene.rib")


save_scene(1)
with open("shade.h", "w") as f:
    f.write(HEADER)
save_shader("tint.sl", "1, 0, 0")

port, dport = free_port(), free_port()
render = subprocess.Popen([RENDER, "--watch", "--serve", str(port), "scene.rib", "-o", "out.exr"],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
driver = subprocess.Popen(["chromedriver", "--port=%d" % dport], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
session = None
try:
    base = "http://127.0.0.1:%d" % port
    def state():
        try:
            return http("GET", base + "/state", timeout=2)
        except Exception:
            return None

    first = wait_for(lambda: (s := state()) and s["image"] >= 2 and s, "first render")
    check(first is not None and first["errors"] == [], "first render without errors")

    # Issue 18: the Host must be this server (DNS rebinding), HEAD is answered, and
    # clients beyond the cap get 503 instead of a thread each.
    import socket
    def raw(request, read_all=True):
        c = socket.create_connection(("127.0.0.1", port), timeout=5)
        c.sendall(request.encode())
        data = b""
        while read_all:
            chunk = c.recv(65536)
            if not chunk:
                break
            data += chunk
        c.close()
        return data.decode(errors="replace")
    evil = raw("GET /state HTTP/1.1\r\nHost: attacker.example:%d\r\n\r\n" % port)
    check(evil.startswith("HTTP/1.1 421"), "a foreign Host is refused: %r" % evil[:40])
    check(raw("GET /state HTTP/1.1\r\n\r\n").startswith("HTTP/1.1 421"), "no Host is refused")
    head = raw("HEAD /state HTTP/1.1\r\nHost: localhost:%d\r\n\r\n" % port)
    check(head.startswith("HTTP/1.1 200") and head.endswith("\r\n\r\n") and "Content-Length:" in head,
          "HEAD answers with headers only: %r" % head[-60:])
    held = []
    for _ in range(70):
        c = socket.create_connection(("127.0.0.1", port), timeout=5)
        c.sendall(("GET /events HTTP/1.1\r\nHost: 127.0.0.1:%d\r\n\r\n" % port).encode())
        held.append(c)
    time.sleep(1.0)
    busy = 0
    for c in held:
        c.settimeout(0.2)
        try:
            busy += c.recv(64).startswith(b"HTTP/1.1 503")
        except Exception:
            pass
    check(busy >= 6, "clients beyond 64 get 503 (%d did)" % busy)
    for c in held:
        c.close()
    check(wait_for(lambda: state(), "the server answers after the crowd") is not None, "still serving")
    # An idle client (headers trickling in a byte every 0.5 s, never finished) is let
    # go when the 10 s header deadline passes, not held for the 16 KB cap.
    slow = socket.create_connection(("127.0.0.1", port), timeout=5)
    started = time.time()
    closed_after = None
    for ch in ("GET /state HTTP/1.1\r\nX-Pad: " + "a" * 100):
        try:
            slow.sendall(ch.encode())
            slow.settimeout(0.5)
            slow.recv(64)  # the server's answer (421: the headers never ended) or its close
            closed_after = time.time() - started
            break
        except socket.timeout:
            continue
        except OSError:
            closed_after = time.time() - started
            break
    slow.close()
    check(closed_after is not None and 9 <= closed_after <= 14,
          "a trickling client is dropped after the header deadline (%s s)" % closed_after)

    wd = "http://127.0.0.1:%d" % dport
    for _ in range(100):
        try:
            http("GET", wd + "/status", timeout=2)
            break
        except Exception:
            time.sleep(0.1)
    caps = {"capabilities": {"alwaysMatch": {"browserName": "chrome", "goog:chromeOptions": {
        "binary": "/usr/bin/chromium",
        "args": ["--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=800,600"]}}}}
    session = http("POST", wd + "/session", caps, timeout=60)["value"]["sessionId"]
    s = wd + "/session/" + session
    http("POST", s + "/url", {"url": base + "/"})

    # What the page shows: the image's version, its centre pixel, the error box.
    probe = """
      const img = document.getElementById('image');
      const err = document.getElementById('errors');
      let px = null;
      if (img.complete && img.naturalWidth > 0) {
        const c = document.createElement('canvas');
        c.width = img.naturalWidth; c.height = img.naturalHeight;
        const g = c.getContext('2d');
        g.drawImage(img, 0, 0);
        px = Array.from(g.getImageData(c.width >> 1, c.height >> 1, 1, 1).data.slice(0, 3));
      }
      return {version: img.dataset.version || null, px: px, errors: err.hidden ? '' : err.textContent,
              status: document.getElementById('status').textContent, loads: performance.getEntriesByType('navigation').length};
    """

    def page():
        return http("POST", s + "/execute/sync", {"script": probe, "args": []})["value"]

    def dominant(p):
        return "rgb"[p.index(max(p))] if p else None

    p0 = wait_for(lambda: (p := page()) and p["px"] and p, "the page shows the first image")
    check(p0 is not None and dominant(p0["px"]) == "r", "first image is red: %s" % (p0 and p0["px"]))

    save_shader("tint.sl", "0, 1, 0")
    p1 = wait_for(lambda: (p := page()) and dominant(p["px"]) == "g" and p, "the image turns green after the edit")
    check(p1 is not None and p1["errors"] == "", "no error after a good edit")

    save_shader("tint.sl", None)  # broken
    p2 = wait_for(lambda: (p := page()) and p["errors"] and p, "the page shows the compile error")
    if p2:
        first_line = p2["errors"].splitlines()[0]
        check(re.match(r"^\S*tint\.sl:\d+:\d+: error: ", first_line) is not None,
              "the error reads file:line:col: %r" % first_line)
        check(dominant(p2["px"]) == "g", "the last good image stays: %s" % p2["px"])
        if SHOT:
            png = base64.b64decode(http("GET", s + "/screenshot")["value"])
            os.makedirs(os.path.dirname(os.path.abspath(SHOT)), exist_ok=True)
            with open(SHOT, "wb") as f:
                f.write(png)

    save_shader("tint.sl", "0, 0, 1")
    p3 = wait_for(lambda: (p := page()) and not p["errors"] and dominant(p["px"]) == "b" and p,
                  "the error goes away and the image turns blue")
    check(p3 is not None and p3["loads"] == 1, "the page was never reloaded")

    # Without the browser: a parameter edit in the RIB and an edit of an #include
    # both re-render (the full pass writes out.exr again).
    def full_renders():
        return state()["revision"]

    def out_time():
        return os.stat("out.exr").st_mtime_ns if os.path.exists("out.exr") else 0

    t0 = out_time()
    save_scene(0.5)
    wait_for(lambda: out_time() > t0 and (state() or {}).get("status") == "up to date", "a RIB parameter edit re-renders")
    t1 = out_time()
    with open("shade.h", "w") as f:
        f.write(HEADER.replace("0.35", "0.1"))
    wait_for(lambda: out_time() > t1 and (state() or {}).get("status") == "up to date", "an #include edit re-renders")

    # Textures: a shader that reads one; rewriting the file re-renders with it.
    def write_texture(rgb):
        subprocess.run(["oiiotool", "--pattern", "constant:color=%s" % rgb, "8x8", "3", "-o", "tex.tmp.exr"], check=True)
        os.replace("tex.tmp.exr", "tex.exr")

    def centre():
        out = subprocess.run(["oiiotool", "out.exr", "--cut", "1x1+120+80", "--printstats"], capture_output=True,
                             text=True).stdout
        m = re.search(r"Stats Avg: ([-\d.e]+) ([-\d.e]+) ([-\d.e]+)", out)
        return [float(x) for x in m.groups()] if m else None

    write_texture("1,0,0")
    t2 = out_time()
    with open("tint.sl.new", "w") as f:
        f.write('surface tint(float gain = 1) {\n  Oi = Os;\n  Ci = Os * color texture("tex.exr", 0.5, 0.5);\n}\n')
    os.replace("tint.sl.new", "tint.sl")
    wait_for(lambda: out_time() > t2 and (state() or {}).get("status") == "up to date" and (c := centre()) and c[0] > 0.9,
             "a textured shader renders its texture (red)")
    t3 = out_time()
    write_texture("0,0,1")
    c = wait_for(lambda: out_time() > t3 and (state() or {}).get("status") == "up to date" and (c := centre()) and
                 c[2] > 0.9 and c, "an edited texture is read again (blue)")
    check(c is not None and c[0] < 0.1, "the old texture is gone: %s" % c)
finally:
    if session:
        try:
            http("DELETE", wd + "/session/" + session, timeout=20)
        except Exception:
            pass
    driver.terminate()
    driver.wait(timeout=20)
    render.send_signal(signal.SIGINT)
    try:
        code = render.wait(timeout=20)
    except subprocess.TimeoutExpired:
        render.kill()
        code = "hung"
    log = render.stdout.read()

check(code == 0, "Ctrl-C stops the renderer with exit code 0 (got %s)" % code)
check("live: stopped" in log, "it says it stopped")
left = [f for f in os.listdir(".") if f.startswith(".") or ".tmp" in f]
check(not left, "no temporary files left: %s" % left)
check(os.path.exists("out.exr"), "the full render was written")
print(log)
print("live: %d failures" % len(failures))
sys.exit(1 if failures else 0)
