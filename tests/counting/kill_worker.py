"""Worker for test_kill: marks craters in a loop until it is killed (SIGKILL).

Prints ``done <mark_id>`` after each add has returned, i.e. after the session saved it.
Not a test module (no ``test_`` prefix).
"""

import sys

from counting.session import CountingSession
from ctem.io import SurfaceMeta


def main(directory):
    surface = SurfaceMeta(surface_id="kill-test", pixel_size_m=1.0, shape=(256, 256))
    session = CountingSession.open(surface, "victim", directory)
    i = 0
    while True:
        i += 1
        mark = session.add(float(i % 256), float((7 * i) % 256), 10.0 + i % 50)
        if i % 5 == 0:
            session.move(mark.mark_id, 1.0, 2.0)
        print(f"done {mark.mark_id}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1])
