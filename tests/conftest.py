"""Shared test set-up. Under CLAPVIEW_REQUIRE_ALL=1 (set by .ci/run) a skipped test fails:
CI has every system package installed, so a skip there means a broken install."""

import os

import pytest

REQUIRE_ALL = os.environ.get("CLAPVIEW_REQUIRE_ALL") == "1"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if REQUIRE_ALL and report.skipped and not hasattr(report, "wasxfail"):
        report.outcome = "failed"
        reason = report.longrepr[-1] if isinstance(report.longrepr, tuple) else report.longrepr
        report.longrepr = f"skipped under CLAPVIEW_REQUIRE_ALL=1: {reason}"


@pytest.fixture(scope="session")
def gl_context():
    """The one headless GL context of the test session (Mesa llvmpipe through EGL here)."""
    from clapview.errors import ClapviewError
    from clapview.render import gl

    try:
        ctx = gl.create_context()
    except ClapviewError as error:
        pytest.skip(f"no headless OpenGL 3.3 (install libegl1 libgl1-mesa-dri): {error}")
    yield ctx
    ctx.release()
