"""--gui as a person would see it: a short run's window on a virtual X display (Xvfb),
screenshots at two moments (kept as test artifacts), and the same formation errors as a
headless run; without a display --gui refuses before starting anything."""
import os
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]

LAUNCH = [sys.executable, '-m', 'sim_bridge.run.launcher']
RUN_LIMIT_S = 900.0      # [s wall] bounds against a hang, never an expectation


@pytest.fixture(scope='module')
def xvfb_display():
    from sim_bridge.tools.live_window import start_xvfb, xvfb_command
    xvfb, why = xvfb_command(install=True)
    if xvfb is None:
        pytest.skip(f'no virtual X display for the --gui test: {why}')
    server, display = start_xvfb(xvfb)
    yield display
    server.terminate()
    server.wait()


def _env(repo_root, **extra):
    env = {k: v for k, v in os.environ.items() if k != 'DISPLAY'}
    return {**env, 'REPO_ROOT': str(repo_root), **extra}


def test_gui_without_a_display_says_so_before_starting_anything(repo_root, tmp_path):
    run_dir = tmp_path / 'run'
    result = subprocess.run(LAUNCH + ['quick', '--gui', '--run-dir', str(run_dir)],
                            cwd=repo_root, capture_output=True, text=True, timeout=60,
                            env=_env(repo_root))
    assert result.returncode == 2
    assert '--gui needs a display, and $DISPLAY is not set' in result.stderr
    assert 'Traceback' not in result.stderr + result.stdout
    assert not run_dir.exists()            # nothing was started, nothing written
    result = subprocess.run(LAUNCH + ['quick', '--gui', '--run-dir', str(run_dir)],
                            cwd=repo_root, capture_output=True, text=True, timeout=60,
                            env=_env(repo_root, DISPLAY=':1999'))
    assert result.returncode == 2 and "cannot open display ':1999'" in result.stderr
    assert not run_dir.exists()


def test_gui_window_shows_the_run_and_changes_nothing(repo_root, tmp_path, xvfb_display,
                                                      ros_node):
    from sim_bridge.tools.live_window import (blank_problem, grab_window, mean_difference,
                                              wait_for_sim_time)
    duration = '6'
    headless = tmp_path / 'headless'
    result = subprocess.run(LAUNCH + ['quick', '--duration', duration, '--no-record',
                                      '--no-plots', '--quiet', '--run-dir', str(headless)],
                            cwd=repo_root, capture_output=True, text=True,
                            timeout=RUN_LIMIT_S, env=_env(repo_root))
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]

    gui = tmp_path / 'gui'
    # Paced (3 s of wall time at least): the window is grabbed at two moments of the run.
    proc = subprocess.Popen(LAUNCH + ['quick', '--duration', duration, '--gui', '--max-rtf',
                                      '2', '--no-record', '--no-plots', '--quiet', '--run-dir',
                                      str(gui)],
                            cwd=repo_root, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=_env(repo_root, DISPLAY=xvfb_display))
    shots = []
    try:
        for t in (1.0, 4.0):       # two moments of simulated time, read from /clock
            seen = wait_for_sim_time(ros_node, t, proc, RUN_LIMIT_S)
            assert seen is not None, 'the --gui run ended before t = %g s' % t
            image = grab_window(xvfb_display)
            image.save(tmp_path / f'window_t{t:g}.png')        # the test's artifacts
            shots.append(image)
        out, _ = proc.communicate(timeout=RUN_LIMIT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out[-3000:]
    for image in shots:
        assert blank_problem(image) is None, blank_problem(image)
        assert (image.width, image.height) == (1024, 768)      # the PyBullet window
    assert mean_difference(*shots) > 1.0, 'the window did not change between t = 1 and 4 s'
    print(f'screenshots: {tmp_path}/window_t1.png, window_t4.png; mean difference '
          f'{mean_difference(*shots):.1f} grey levels')
    # The window only looks: lockstep gives the headless run's errors to the last bit.
    assert (gui / 'formation_errors.csv').read_text() == \
        (headless / 'formation_errors.csv').read_text()
    assert 'gui: window open' in (gui / 'logs' / 'plant.log').read_text()
