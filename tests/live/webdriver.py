"""A minimal WebDriver client for Debian's chromium through chromedriver (standard
library only), for the live page's tests."""
import json
import socket
import subprocess
import time
import urllib.request


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def http(method, url, body=None, timeout=30):
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request(url, data=data, method=method, headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=timeout) as r:
        return json.loads(r.read().decode() or "null")


class Browser:
    """Headless chromium with one session; `close()` ends both."""

    def __init__(self, width=1100, height=800):
        self.port = free_port()
        self.driver = subprocess.Popen(["chromedriver", "--port=%d" % self.port],
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.base = "http://127.0.0.1:%d" % self.port
        for _ in range(100):
            try:
                http("GET", self.base + "/status", timeout=2)
                break
            except Exception:
                time.sleep(0.1)
        caps = {"capabilities": {"alwaysMatch": {"browserName": "chrome", "goog:chromeOptions": {
            "binary": "/usr/bin/chromium",
            "args": ["--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                     "--window-size=%d,%d" % (width, height)]}}}}
        self.session = http("POST", self.base + "/session", caps, timeout=60)["value"]["sessionId"]
        self.s = self.base + "/session/" + self.session

    def go(self, url):
        http("POST", self.s + "/url", {"url": url})

    def js(self, script, *args):
        return http("POST", self.s + "/execute/sync", {"script": script, "args": list(args)})["value"]

    def element(self, css):
        v = http("POST", self.s + "/element", {"using": "css selector", "value": css})["value"]
        return next(iter(v.values()))

    def click(self, css):
        http("POST", self.s + "/element/%s/click" % self.element(css), {})

    def drag(self, css, points, step_ms=8):
        """A mouse drag through `points` (offsets from the element's centre, CSS px)."""
        el = self.element(css)
        origin = {"element-6066-11e4-a52e-4f735466cecf": el}
        acts = [{"type": "pointerMove", "duration": 0, "origin": origin, "x": int(points[0][0]), "y": int(points[0][1])},
                {"type": "pointerDown", "button": 0}]
        for x, y in points[1:]:
            acts.append({"type": "pointerMove", "duration": step_ms, "origin": origin, "x": int(x), "y": int(y)})
        acts.append({"type": "pointerUp", "button": 0})
        http("POST", self.s + "/actions", {"actions": [{"type": "pointer", "id": "mouse",
                                                          "parameters": {"pointerType": "mouse"}, "actions": acts}]},
             timeout=60)

    def close(self):
        try:
            http("DELETE", self.s, timeout=20)
        except Exception:
            pass
        self.driver.terminate()
        self.driver.wait(timeout=20)
