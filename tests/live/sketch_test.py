#!/usr/bin/env python3
"""Sketching on the live page (issue 14, docs/contouring.md "Sketching") in headless
Chromium with scripted pointer input: the bunny contouring scene renders; an
axis is drawn over the bunny with the mouse; the renderer casts it onto the
surface, writes bunny.sketch.rib (the points on the bunny's surface) and renders
again; a ROI curve is drawn; undo drops it. Prints the round trip (pointer up to
the new image on the page).

usage: sketch_test.py RENDER OUTDIR SHARED
"""
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from webdriver import Browser, free_port, http  # noqa: E402

RENDER, OUT, SHARED = sys.argv[1], sys.argv[2], os.path.abspath(sys.argv[3])
HERE = os.path.dirname(os.path.abspath(__file__))
failures = []


def check(cond, what):
    print(("ok: " if cond else "FAIL: ") + what, flush=True)
    if not cond:
        failures.append(what)


def wait_for(pred, what, timeout=60):
    end = time.time() + timeout
    while time.time() < end:
        v = pred()
        if v:
            return v
        time.sleep(0.05)
    check(False, what + " (timed out)")
    return None


def sketches(path):
    out = []
    if os.path.exists(path):
        for line in open(path):
            m = re.match(r"# sketch (axis|roi) (.*)", line)
            if m:
                v = [float(x) for x in m.group(2).split()]
                out.append((m.group(1), [tuple(v[i:i + 3]) for i in range(0, len(v), 3)]))
    return out


# The bunny's vertices in world space (the scene's Translate 0.2 -0.95 0, Scale 10).
verts = []
for line in open(os.path.join(SHARED, "models", "stanford-bunny.obj")):
    if line.startswith("v "):
        x, y, z = map(float, line.split()[1:4])
        verts.append((10 * x + 0.2, 10 * y - 0.95, 10 * z))


def distance_to_bunny(p):
    return math.sqrt(min((p[0] - v[0]) ** 2 + (p[1] - v[1]) ** 2 + (p[2] - v[2]) ** 2 for v in verts))


shutil.rmtree(OUT, ignore_errors=True)
os.makedirs(OUT)
os.chdir(OUT)
scene = open(os.path.join(HERE, "..", "..", "scenes", "contouring", "bunny.rib")).read()
scene = scene.replace('"../../../shared/models:&"', '"%s/models:&"' % SHARED)
open("bunny.rib", "w").write(scene)  # no sketch file yet: the server makes an empty one

port = free_port()
render = subprocess.Popen([RENDER, "--watch", "--serve", str(port), "bunny.rib", "-o", "out.exr"],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
browser = None
base = "http://127.0.0.1:%d" % port


def state():
    try:
        return http("GET", base + "/state", timeout=2)
    except Exception:
        return None


try:
    first = wait_for(lambda: (s := state()) and s["image"] >= 2 and s["status"] != "compiling" and s, "first render")
    check(first is not None and first["width"] == 960, "the page knows the frame's size")
    check(os.path.exists("bunny.sketch.rib"), "an empty sketch file for the scene to read")
    browser = Browser()
    browser.go(base + "/")
    version = lambda: browser.js("return document.getElementById('image').dataset.version || null")
    wait_for(lambda: version(), "the page shows an image")
    w, h = browser.js("const r = document.getElementById('image').getBoundingClientRect(); return [r.width, r.height];")
    # From the tail over the back to the head, in CSS px from the image's centre
    # (the frame's 960 x 640 scaled to the page).
    sx, sy = w / 960, h / 640
    frame = [(620, 430), (560, 330), (480, 280), (400, 270), (330, 250), (300, 200), (290, 150)]
    path = []
    for (ax, ay), (bx, by) in zip(frame, frame[1:]):
        for k in range(12):
            t = k / 12
            path.append(((ax + (bx - ax) * t) * sx - w / 2, (ay + (by - ay) * t) * sy - h / 2))
    path.append((frame[-1][0] * sx - w / 2, frame[-1][1] * sy - h / 2))
    browser.click("#axis")
    before = version()
    browser.drag("#image", path)
    t_up = time.time()
    new = wait_for(lambda: (v := version()) and v != before and v, "a new image after the axis")
    round_trip = time.time() - t_up
    print("sketch round trip (pointer up to new image on the page): %.2f s" % round_trip, flush=True)
    curves = sketches("bunny.sketch.rib")
    check(len(curves) == 1 and curves[0][0] == "axis", "the axis is in bunny.sketch.rib")
    if curves:
        pts = curves[0][1]
        worst = max(distance_to_bunny(p) for p in pts)
        check(len(pts) >= 10, "the axis has %d points" % len(pts))
        check(worst < 0.03, "its points lie on the bunny's surface (worst %.4f from a vertex)" % worst)
    full = wait_for(lambda: (s := state()) and s["status"] == "up to date" and s["errors"] == [] and s,
                    "a full render with the axis, no errors")
    check(full is not None, "the re-render has no errors")
    # A ROI curve around the back, then undo.
    ring = [(430 + 60 * math.cos(a) , 300 + 40 * math.sin(a)) for a in [2 * math.pi * i / 40 for i in range(41)]]
    browser.click("#axis")  # off
    browser.click("#roi")
    browser.drag("#image", [(x * sx - w / 2, y * sy - h / 2) for x, y in ring])
    wait_for(lambda: len(sketches("bunny.sketch.rib")) == 2, "the ROI curve in the sketch file")
    check("point roicurve" in open("bunny.sketch.rib").read(), "the scene reads it as a roicurve")
    browser.click("#undo")
    wait_for(lambda: len(sketches("bunny.sketch.rib")) == 1, "undo drops the last curve")
    check("point roicurve" not in open("bunny.sketch.rib").read(), "no ROI curve after undo")
finally:
    if browser:
        browser.close()
    render.send_signal(signal.SIGINT)
    try:
        code = render.wait(timeout=30)
    except subprocess.TimeoutExpired:
        render.kill()
        code = "hung"
    log = render.stdout.read()

check(code == 0, "Ctrl-C stops the renderer with exit code 0 (got %s)" % code)
left = [f for f in os.listdir(".") if ".tmp" in f]
check(not left, "no temporary files left: %s" % left)
print(log)
print("sketch: %d failures" % len(failures))
sys.exit(1 if failures else 0)
