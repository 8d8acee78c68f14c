#!/usr/bin/python3
"""test-serve-page.py: the page of gsc-serve in headless Chromium, as a
person uses it: open it, choose a silhouette through its file input, wait
for the five hits (the names gsc-query gives, their pictures loaded), click
one, see the correspondence drawn (a line per pair of the answer), save a
screenshot; then drop a file on it (a synthetic drop event), and choose a
file that is not a shape, whose message from the server is shown.
Skipped (77) without selenium, Chromium or chromedriver.

Usage: test-serve-page.py BUILD_DIR [--db STORE --query FILE] [--click N]
                          [--screenshot OUT.png]
Without --db it makes a store of generated shapes in a temporary folder."""
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile

passed = failed = 0


def check(cond, what):
    global passed, failed
    if cond:
        passed += 1
    else:
        failed += 1
        print("FAIL: " + what, file=sys.stderr)
    return cond


def main(argv):
    build = argv[1]
    opt = {"--db": None, "--query": None, "--screenshot": None, "--click": "2"}
    rest = argv[2:]
    while rest:
        if rest[0] not in opt or len(rest) < 2:
            print("usage: test-serve-page.py BUILD_DIR [--db STORE --query FILE] "
                  "[--click N] [--screenshot OUT.png]", file=sys.stderr)
            return 2
        opt[rest[0]] = rest[1]
        rest = rest[2:]
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
        from selenium.webdriver.common.by import By
        from selenium.webdriver.support.ui import WebDriverWait
    except ImportError:
        print("python3-selenium is missing (tools/setup installs it): skipped")
        return 77
    chromium = shutil.which("chromium") or "/usr/bin/chromium"
    driver_bin = shutil.which("chromedriver") or "/usr/bin/chromedriver"
    if not (os.access(chromium, os.X_OK) and os.access(driver_bin, os.X_OK)):
        print("chromium or chromium-driver is missing (tools/setup installs them): skipped")
        return 77
    cli = os.path.join(build, "cli")
    with tempfile.TemporaryDirectory(prefix="gsc-serve-page-") as t:
        db, query = opt["--db"], opt["--query"]
        if not db:
            subprocess.run([cli + "/gsc-gen", "--dataset", t + "/set", "--count", "3"],
                           check=True, capture_output=True)
            db = t + "/s.db"
            subprocess.run([cli + "/gsc-index", "build", "--db", db, "--labels",
                            t + "/set/labels.tsv", t + "/set"], check=True, capture_output=True)
            query = t + "/query.png"
            subprocess.run([cli + "/gsc-gen", "star", "--rotate", "30", "--noise", "1",
                            "-o", query], check=True, capture_output=True)
        want = json.loads(subprocess.run([cli + "/gsc-query", "--db", db, "--json", "--top", "5",
                                          query], check=True, capture_output=True).stdout)
        err = open(t + "/server.err", "w")
        server = subprocess.Popen([cli + "/gsc-serve", "--db", db, "--port", "0"],
                                  stdout=subprocess.PIPE, stderr=err, text=True)
        driver = None
        try:
            line = server.stdout.readline()
            url = line[line.index("http://"):].split()[0]
            opts = webdriver.ChromeOptions()
            opts.binary_location = chromium
            for a in ("--headless=new", "--no-sandbox", "--disable-gpu",
                      "--disable-dev-shm-usage", "--window-size=1120,1000"):
                opts.add_argument(a)
            driver = webdriver.Chrome(service=Service(executable_path=driver_bin), options=opts)
            wait = WebDriverWait(driver, 60)
            driver.get(url)
            check(driver.title == "gsc-serve", "the page's title is %r" % driver.title)
            driver.find_element(By.ID, "file").send_keys(os.path.abspath(query))
            hits = wait.until(lambda d: d.find_elements(By.CSS_SELECTOR, ".hit")
                              if len(d.find_elements(By.CSS_SELECTOR, ".hit")) == 5 else None)
            names = [h.get_attribute("title") for h in hits]
            check(names == [r["name"] for r in want["results"]],
                  "the page's hits %s are not gsc-query's %s"
                  % (names, [r["name"] for r in want["results"]]))
            status = driver.find_element(By.ID, "status").text
            check("5 hits for " + os.path.basename(query) in status, "status: %r" % status)
            check(os.path.basename(query) in driver.find_element(By.CSS_SELECTOR, ".query").text,
                  "the query card lacks the file's name")
            check(driver.find_elements(By.CSS_SELECTOR, ".query svg polygon"),
                  "the query card has no silhouette")
            loaded = wait.until(lambda d: d.execute_script(
                "const im = Array.from(document.querySelectorAll('.hit img'));"
                "return im.length == 5 && im.every(i => i.complete) ? "
                "im.map(i => i.naturalWidth) : null;"))
            check(all(w > 0 for w in loaded), "hit pictures not loaded: %s" % loaded)
            k = int(opt["--click"]) - 1
            hits[k].click()
            lines = wait.until(lambda d: d.find_elements(By.CSS_SELECTOR, "#corr-svg line"))
            title = driver.find_element(By.CSS_SELECTOR, "#corr h2").text
            check(names[k] in title, "the correspondence title %r lacks %s" % (title, names[k]))
            npairs = driver.execute_script("return answer.results[%d].pairs.length;" % k)
            check(len(lines) == npairs and npairs >= 90,
                  "%d lines drawn for %d pairs" % (len(lines), npairs))
            check("sel" in hits[k].get_attribute("class"), "the clicked hit is not marked")
            if opt["--screenshot"]:
                check(driver.save_screenshot(opt["--screenshot"]), "screenshot")
            else:
                check(driver.save_screenshot(t + "/page.png") and
                      os.path.getsize(t + "/page.png") > 10000, "screenshot")
            # A file dropped on the page (a synthetic drop event carrying
            # the server's own picture of a hit): queried the same way.
            driver.set_script_timeout(60)
            driver.execute_async_script(
                "const done = arguments[arguments.length - 1];"
                "fetch('/shape/' + encodeURIComponent(arguments[0])).then(r => r.blob())"
                ".then(b => { const dt = new DataTransfer();"
                "dt.items.add(new File([b], 'dropped.png', {type: 'image/png'}));"
                "document.getElementById('drop').dispatchEvent(new DragEvent('drop',"
                "{dataTransfer: dt, bubbles: true, cancelable: true})); done(true); });",
                names[k])
            wait.until(lambda d: "hits for dropped.png" in d.find_element(By.ID, "status").text)
            dropped = [h.get_attribute("title")
                       for h in driver.find_elements(By.CSS_SELECTOR, ".hit")]
            check(names[k] in dropped, "the dropped picture of %s found %s" % (names[k], dropped))
            check(not driver.find_elements(By.CSS_SELECTOR, "#corr-svg"),
                  "the old correspondence stays after a new query")
            # A file that is not a shape: the server's message, shown.
            with open(t + "/noise.png", "wb") as f:
                f.write(os.urandom(2000))
            driver.find_element(By.ID, "file").send_keys(t + "/noise.png")
            wait.until(lambda d: "error" in d.find_element(By.ID, "status").get_attribute("class"))
            status = driver.find_element(By.ID, "status").text
            check("neither an image" in status, "the error shown is %r" % status)
        finally:
            if driver:
                driver.quit()
            server.send_signal(signal.SIGTERM)
            rc = server.wait(timeout=30)
            err.close()
        check(rc == 0, "the server exited %d on SIGTERM" % rc)
    print("%d passed, %d failed" % (passed, failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
