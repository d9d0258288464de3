"""docs/motions.md's gallery of the motions: each built-in at a quarter of its mean cycle (condition
x, every cycle alike), drawn by `clapview snapshot`, side by side with its name.
Run: python docs/motions.py OUT.png"""

import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image, ImageDraw, ImageFont

from clapview.stimulus import motion_library

SIZE = (400, 320)


def main(out):
    stills = []
    with tempfile.TemporaryDirectory() as folder:
        for name in motion_library.BUILT_IN:
            path = Path(folder) / f"{name}.png"
            time_s = 0.25 * motion_library.load(name).mean_period_s
            subprocess.run([sys.executable, "-m", "clapview", "snapshot", "--motion", name,
                            "--condition", "x", "--time", repr(time_s), "--size",
                            "x".join(map(str, SIZE)), "--out", str(path)], check=True)
            stills.append((name, Image.open(path).convert("RGB")))
    sheet = Image.new("RGB", (SIZE[0] * len(stills), SIZE[1]), "white")
    draw = ImageDraw.Draw(sheet)
    font = ImageFont.load_default(size=22)
    for k, (name, still) in enumerate(stills):
        sheet.paste(still, (k * SIZE[0], 0))
        draw.text((k * SIZE[0] + 14, SIZE[1] - 36), name, fill=(20, 20, 20), font=font)
    sheet.save(out)


if __name__ == "__main__":
    main(sys.argv[1])
