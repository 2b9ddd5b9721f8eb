"""Screenshots of the live 3-D window (``--gui``) on a virtual X display (Xvfb).

    python -m sim_bridge.tools.live_window --out docs/images/live_window.png \
        [--scenario sim2_canyon] [--at 24] [--duration 26]

Starts Xvfb on a free display (Debian's ``xvfb``; as root it is installed with apt-get
when missing), runs the scenario with ``--gui`` there, waits for the simulated time
``--at`` on /clock and saves the window as a PNG (Pillow's ImageGrab of the X display),
then stops the run. The helpers (xvfb_command, start_xvfb, grab_window, blank_problem,
mean_difference) are what test/system/test_sys_gui.py uses.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Optional, Tuple

SCREEN = '1280x1024x24'
XVFB_START_S = 20.0      # [s wall] for Xvfb to name its display (a bound, not a pace)


def xvfb_command(install: bool = True) -> Tuple[Optional[str], str]:
    """(path of Xvfb, '') or (None, why not). With ``install``, as root on Debian,
    a missing Xvfb is installed (``apt-get install -y xvfb``, after ``apt-get update``
    if the first try fails)."""
    found = shutil.which('Xvfb')
    if found:
        return found, ''
    if not install:
        return None, 'Xvfb is not installed (Debian: apt-get install -y xvfb)'
    if os.geteuid() != 0 or not shutil.which('apt-get'):
        return None, ('Xvfb is not installed and cannot be installed here (needs root and '
                      'apt-get): apt-get install -y xvfb')
    env = {**os.environ, 'DEBIAN_FRONTEND': 'noninteractive'}
    for step in (['apt-get', 'install', '-y', '-qq', 'xvfb'], ['apt-get', 'update', '-qq'],
                 ['apt-get', 'install', '-y', '-qq', 'xvfb']):
        subprocess.run(step, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                       stdin=subprocess.DEVNULL, check=False, timeout=600)
        if shutil.which('Xvfb'):
            return shutil.which('Xvfb'), ''
    return None, 'apt-get install -y xvfb failed: no Xvfb'


def start_xvfb(xvfb: str, screen: str = SCREEN) -> Tuple[subprocess.Popen, str]:
    """Start Xvfb on a free display; (process, ':N'). RuntimeError if it names none."""
    read_fd, write_fd = os.pipe()
    proc = subprocess.Popen([xvfb, '-displayfd', str(write_fd), '-screen', '0', screen,
                             '-nolisten', 'tcp'], pass_fds=(write_fd,),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write_fd)
    digits = b''
    deadline = time.monotonic() + XVFB_START_S
    with os.fdopen(read_fd, 'rb') as pipe:
        os.set_blocking(pipe.fileno(), False)
        while time.monotonic() < deadline and proc.poll() is None and not digits.endswith(b'\n'):
            chunk = pipe.read(16)
            if chunk:
                digits += chunk
            else:
                time.sleep(0.05)
    if not digits.strip().isdigit():
        proc.kill()
        proc.wait()
        raise RuntimeError(f'Xvfb did not start (exit code {proc.poll()})')
    return proc, f':{int(digits)}'


def grab_window(display: str):
    """The X screen of ``display`` cropped to what is drawn (the PyBullet window), as a
    Pillow RGB image."""
    from PIL import ImageGrab
    image = ImageGrab.grab(xdisplay=display).convert('RGB')
    box = image.getbbox()
    return image.crop(box) if box else image


def blank_problem(image) -> Optional[str]:
    """None if the image shows something, else why it is blank: one colour, or nearly
    (grey-level spread below 5), or smaller than 200 x 150 px."""
    from PIL import ImageStat
    if image.width < 200 or image.height < 150:
        return f'the window is {image.width} x {image.height} px'
    spread = ImageStat.Stat(image.convert('L')).stddev[0]
    if spread < 5.0:
        return f'the picture is (nearly) one colour: grey-level spread {spread:.2f}'
    return None


def mean_difference(a, b) -> float:
    """Mean absolute grey-level difference of two images (of the same size; else the
    larger is cropped)."""
    from PIL import ImageChops, ImageStat
    w, h = min(a.width, b.width), min(a.height, b.height)
    diff = ImageChops.difference(a.convert('L').crop((0, 0, w, h)),
                                 b.convert('L').crop((0, 0, w, h)))
    return ImageStat.Stat(diff).mean[0]


def wait_for_sim_time(node, t_s: float, proc, limit_s: float) -> Optional[float]:
    """Spin ``node`` until /clock reaches t_s (None if ``proc`` ends or limit_s [s wall]
    passes first); the simulated time seen."""
    import rclpy
    from rosgraph_msgs.msg import Clock
    from formation_base.qos import CLOCK_QOS
    seen = [None]

    def on_clock(msg):
        seen[0] = msg.clock.sec + msg.clock.nanosec * 1e-9
    sub = node.create_subscription(Clock, '/clock', on_clock, CLOCK_QOS)
    try:
        deadline = time.monotonic() + limit_s
        while time.monotonic() < deadline and proc.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.05)
            if seen[0] is not None and seen[0] >= t_s:
                return seen[0]
        return None
    finally:
        node.destroy_subscription(sub)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='live_window', description=__doc__.split('\n')[0])
    parser.add_argument('--out', type=Path, required=True, help='PNG to write')
    parser.add_argument('--scenario', default='sim2_canyon')
    parser.add_argument('--at', type=float, default=24.0, help='simulated time of the '
                        'screenshot [s]')
    parser.add_argument('--duration', type=float, default=26.0, help='simulated time to run')
    parser.add_argument('--follow', choices=('centroid', 'leader'), default='centroid')
    args = parser.parse_args(argv)
    if not 0 < args.at < args.duration:
        print('live_window: need 0 < --at < --duration', file=sys.stderr)
        return 2
    xvfb, why = xvfb_command()
    if xvfb is None:
        print(f'live_window: {why}', file=sys.stderr)
        return 2
    import tempfile
    import rclpy
    server, display = start_xvfb(xvfb)
    run_dir = Path(tempfile.mkdtemp(prefix='live_window.')) / 'run'
    env = {**os.environ, 'DISPLAY': display}
    launcher = subprocess.Popen(
        [sys.executable, '-m', 'sim_bridge.run.launcher', args.scenario, '--gui',
         '--gui-follow', args.follow, '--duration', str(args.duration), '--no-record',
         '--no-plots', '--quiet', '--run-dir', str(run_dir)], env=env,
        stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    rclpy.init()
    node = rclpy.create_node('live_window_probe')
    try:
        t = wait_for_sim_time(node, args.at, launcher, limit_s=1800.0)
        if t is None:
            print(f'live_window: the run ended before t = {args.at} s (logs in {run_dir})',
                  file=sys.stderr)
            return 1
        image = grab_window(display)
        problem = blank_problem(image)
        if problem:
            print(f'live_window: {problem}', file=sys.stderr)
            return 1
        args.out.parent.mkdir(parents=True, exist_ok=True)
        image.save(args.out)
        print(f'live_window: {args.out} ({image.width} x {image.height} px) at t = {t:.2f} s')
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        if launcher.poll() is None:
            launcher.send_signal(2)
            try:
                launcher.wait(timeout=60)
            except subprocess.TimeoutExpired:
                launcher.kill()
        server.terminate()
        server.wait()


if __name__ == '__main__':
    sys.exit(main())
