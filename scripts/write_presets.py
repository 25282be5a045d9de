"""Write the shipped example configs, ``ctem/presets/*.toml`` and their copies in ``examples/``.

Each file is :func:`ctem.sandbox.preset_configs` written with :func:`ctem.config.to_toml`
under a one-line header; ``tests/ctem/test_sandbox.py`` keeps the files equal to the
generated configs, so run this after changing a preset::

    .venv/bin/python scripts/write_presets.py
"""

from pathlib import Path

from ctem.config import to_toml
from ctem.io import atomic_write_text
from ctem.sandbox import preset_configs

ROOT = Path(__file__).resolve().parents[1]


def preset_text(stem: str, cfg) -> str:
    """The text of one shipped preset file."""
    return (f"# MRF15 example config '{stem}' (ctem.sandbox.preset_configs); "
            f"run: ctem run {stem}.toml --out DIR\n" + to_toml(cfg.to_dict()))


def main() -> None:
    for stem, cfg in preset_configs().items():
        text = preset_text(stem, cfg)
        for folder in (ROOT / "ctem" / "presets", ROOT / "examples"):
            atomic_write_text(folder / f"{stem}.toml", text)
            print(folder / f"{stem}.toml")


if __name__ == "__main__":
    main()
