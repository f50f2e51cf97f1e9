#!/usr/bin/env python3
"""Where an agent went in one episode: a visit map read from the GIF of `hire eval --gif`.

    hire eval RUN_DIR --episodes 1 --seed S --gif ep.gif --tile 8
    python3 scripts/visit-map.py ep.gif 8

Prints the frames, the distinct cells the agent stood on, the goal's cell, the map (a digit per
cell: steps spent there, `#` for 10 or more, `G` the goal) and the steps spent on the goal's four
neighbours. The agent is the red triangle of MiniGrid's renderer (drawn inside its highlighted
view, so (255, 76, 76); the darker reds of its antialiased edge are left out), the goal its
green square: so only for envs with no other red objects (Dynamic-Obstacles' balls are blue; a
red door or key would be taken for the agent). Study §12 (Dynamic-Obstacles-16x16) reads the goal's neighbours. Needs
numpy and Pillow (`pip install numpy pillow`).
"""

import sys

import numpy as np
from PIL import Image, ImageSequence


def cell_of(mask: np.ndarray, tile: int):
    """The cell holding most of `mask`'s pixels, or None when it has none."""
    h, w = mask.shape[0] // tile, mask.shape[1] // tile
    per_cell = mask[: h * tile, : w * tile].reshape(h, tile, w, tile).sum(axis=(1, 3))
    return np.unravel_index(per_cell.argmax(), per_cell.shape) if per_cell.max() > 0 else None


def main() -> None:
    if len(sys.argv) != 3:
        sys.exit("usage: scripts/visit-map.py EPISODE.gif TILE (the --tile given to hire eval)")
    gif, tile = sys.argv[1], int(sys.argv[2])
    counts, goal, frames = None, None, 0
    for frame in ImageSequence.Iterator(Image.open(gif)):
        a = np.asarray(frame.convert("RGB")).astype(int)
        if counts is None:
            counts = np.zeros((a.shape[0] // tile, a.shape[1] // tile), int)
        r, g, b = a[..., 0], a[..., 1], a[..., 2]
        agent = cell_of((r >= 230) & (g <= 90) & (b <= 90), tile)
        if goal is None:
            goal = cell_of((g > 200) & (r < 60) & (b < 60), tile)
        if agent is not None:
            counts[agent] += 1
        frames += 1
    if counts is None:
        sys.exit(f"{gif}: no frames")
    print(f"frames {frames}, distinct cells {int((counts > 0).sum())}, goal cell (row, col) {goal}")
    for row in range(counts.shape[0]):
        marks = []
        for col in range(counts.shape[1]):
            n = counts[row, col]
            marks.append("G" if goal == (row, col) else "." if n == 0 else "#" if n >= 10 else str(n))
        print("".join(marks))
    if goal is not None:
        gr, gc = goal
        near = [(gr - 1, gc), (gr + 1, gc), (gr, gc - 1), (gr, gc + 1)]
        steps = sum(int(counts[p]) for p in near if 0 <= p[0] < counts.shape[0] and 0 <= p[1] < counts.shape[1])
        print(f"steps next to the goal: {steps}")


if __name__ == "__main__":
    main()
