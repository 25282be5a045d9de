"""``ctem count PKG_DIR [--counter NAME]``.

Opens napari with the crater-counting plugin on a counting package (``dem.tif`` +
``surface.json``) or a single-band TIFF DEM, and starts (or resumes) the session of
NAME: every change is saved at once to ``counts-NAME.csv`` beside the package. A run
directory or a truth table is refused: counting is blind. One window per counter and
package: while NAME's session is open elsewhere, a second one is refused.
"""

from __future__ import annotations

import os
import sys


def register(subparsers):
    """Add the ``count`` subcommand."""
    p = subparsers.add_parser("count", help="count craters on a package in napari (blind)",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("pkg_dir", metavar="PKG_DIR",
                   help="counting package folder, or a single-band TIFF DEM")
    p.add_argument("--counter", metavar="NAME",
                   help="your name (letters, digits, _ . -); asked for in the window if omitted")
    p.add_argument("--pixel-size-m", type=float, default=None, metavar="M",
                   help="pixel size [m] of a bare DEM without surface.json")
    p.set_defaults(func=run)
    return p


def display_available() -> bool:
    """Whether a window can be shown (on Linux: an X11 or Wayland display, or a Qt platform)."""
    if not sys.platform.startswith("linux"):
        return True
    return any(os.environ.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM"))


def check_args(args):
    """Validate the arguments without opening a window; return the loaded package.

    Raises
    ------
    UserError
        A refused or unreadable package (see :func:`counting.io.load_package`), a bad
        ``--counter``, a ``--counter`` whose session another live process has open
        (:func:`counting.lock.check_unlocked`), or no ``--counter`` where no window can
        ask for it.
    """
    from counting.io import load_package
    from counting.lock import check_unlocked
    from counting.session import validate_counter_name
    from ctem.errors import UserError

    package = load_package(args.pkg_dir, pixel_size_m=args.pixel_size_m)
    if args.counter is not None:
        validate_counter_name(args.counter)
        try:
            check_unlocked(package.directory, args.counter)
        except UserError as exc:
            raise UserError(f"--{exc}") from None
    elif not display_available():
        raise UserError("--counter: required when no display is available to ask for it "
                        "(a name of letters, digits, _ . -)")
    return package


def run(args) -> int:
    """Check the arguments, open the viewer with the package and run napari's event loop."""
    from ctem.errors import UserError

    check_args(args)
    try:
        import napari
    except ImportError:
        raise UserError("napari: not installed; install the plugin with "
                        "pip install 'ctem-calibration[napari]'") from None
    from counting._widget import open_in_viewer

    open_in_viewer(args.pkg_dir, counter=args.counter, pixel_size_m=args.pixel_size_m)
    napari.run()
    return 0
