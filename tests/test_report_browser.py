"""The report in a real browser (Debian's headless Chromium through selenium): the verdict first, every
figure loaded, nothing wider than the window.  The study is a two-factor calibration on the fault
scene (y = x^2 + offset), the shape of the demo's report: screening, surrogates, congruence map,
fronts, verification."""
import shutil

import pytest

from conftest import write_study
from dem_cal.analysis import fit, screen
from dem_cal.batch import run
from dem_cal.calibration import calibrate, validate
from dem_cal.report import report
from dem_cal.study import load_study

WINDOW = (1400, 900)


def _browser():
    webdriver = pytest.importorskip("selenium.webdriver")
    if not (shutil.which("chromium") and shutil.which("chromedriver")):
        pytest.skip("Debian's chromium and chromium-driver are not installed (bash setup.sh test installs them)")
    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium")
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                 f"--window-size={WINDOW[0]},{WINDOW[1]}"):
        options.add_argument(flag)
    service = webdriver.ChromeService(executable_path=shutil.which("chromedriver"))
    return webdriver.Chrome(options=options, service=service)


def page_facts(path) -> dict:
    """What the browser shows of the HTML file at ``path``."""
    driver = _browser()
    try:
        driver.get(path.resolve().as_uri())
        return driver.execute_script("""
            const imgs = Array.from(document.images);
            const wide = Array.from(document.querySelectorAll('body *')).filter(
                e => e.getBoundingClientRect().right > window.innerWidth + 1 && !e.closest('.scroll'));
            return {images: imgs.length,
                    broken: imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.alt),
                    scroll_width: document.documentElement.scrollWidth, window_width: window.innerWidth,
                    wide: wide.map(e => e.tagName + ' ' + (e.alt || e.className || '')).slice(0, 5),
                    first_section: document.querySelector('body > section').id,
                    first_heading: document.querySelector('h2').innerText};
        """)
    finally:
        driver.quit()


def test_the_report_leads_with_the_verdict_and_fits_the_window(tmp_path, fault_scenes):
    st = load_study(write_study(tmp_path, {
        "name": "two_factors", "scene": "faulty",
        "factors": [{"name": "x", "low": 0.0, "high": 2.0, "unit": "m"},
                    {"name": "offset_m2", "low": 0.0, "high": 1.0, "unit": "m^2"}],
        "plans": [{"name": "screen", "design": "full_factorial", "levels": 2},
                  {"name": "rsm", "design": "central_composite", "face": "faced", "center": 1}],
        "surrogate": {"terms": "quadratic", "selection": None, "q2_threshold": 0.5},
        "calibration": {"replicates": 2, "nsga2": {"pop_size": 12, "generations": 10}},
        "targets": [{"response": "y", "value": 2.5, "unit": "-", "tolerance": 0.1}],
        "replicates": 2, "executor": {"jobs": 2}}))
    run(st)
    screen(st)
    fit(st)
    calibrate(st)
    validate(st)
    facts = page_facts(report(st))
    assert facts["first_section"] == "summary"
    assert facts["first_heading"] == "max_probability: congruent"  # the default pick, y = 2.5 is reachable
    assert facts["images"] >= 4 and facts["broken"] == []  # screening, parity, congruence map, verification
    assert facts["scroll_width"] <= facts["window_width"], facts["wide"]
