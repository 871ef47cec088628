"""A dependency-free line plot (PIL) for benchmark figures: curves over a shared x axis, a legend, ticks."""

from __future__ import annotations

from pathlib import Path

from PIL import Image, ImageDraw

COLOURS = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189), (127, 127, 127)]


def line_plot(path: Path, series: dict[str, tuple[list[float], list[float]]], title: str, xlabel: str,
              ylabel: str, hlines: dict[str, float] | None = None, size: tuple[int, int] = (720, 420)) -> Path:
    """PNG of `series` (label -> (xs, ys)) with dashed horizontal reference lines `hlines` (label -> y)."""
    width, height = size
    left, right, top, bottom = 70, 20, 40, 50
    xs = [x for v in series.values() for x in v[0]]
    ys = [y for v in series.values() for y in v[1]] + list((hlines or {}).values())
    x0, x1 = min(xs), max(xs) if max(xs) > min(xs) else min(xs) + 1
    y0, y1 = min(0.0, min(ys)), max(ys) * 1.1 if max(ys) > 0 else 1.0
    image = Image.new("RGB", size, (255, 255, 255))
    draw = ImageDraw.Draw(image)

    def px(x: float, y: float) -> tuple[float, float]:
        return (left + (x - x0) / (x1 - x0) * (width - left - right),
                height - bottom - (y - y0) / (y1 - y0) * (height - top - bottom))

    draw.rectangle([left, top, width - right, height - bottom], outline=(0, 0, 0))
    for i in range(6):
        y = y0 + (y1 - y0) * i / 5
        _, py = px(x0, y)
        draw.line([left - 4, py, left, py], fill=(0, 0, 0))
        draw.text((6, py - 6), f"{y:.2f}", fill=(0, 0, 0))
        x = x0 + (x1 - x0) * i / 5
        pxx, _ = px(x, y0)
        draw.line([pxx, height - bottom, pxx, height - bottom + 4], fill=(0, 0, 0))
        draw.text((pxx - 10, height - bottom + 8), f"{x:.0f}", fill=(0, 0, 0))
    draw.text((width / 2 - 40, height - 20), xlabel, fill=(0, 0, 0))
    draw.text((6, 12), ylabel, fill=(0, 0, 0))
    draw.text((width / 2 - 3 * len(title), 12), title, fill=(0, 0, 0))
    legend_y = top + 6
    for k, (label, y) in enumerate((hlines or {}).items()):
        colour = COLOURS[-1 - k % 2]
        _, py = px(x0, y)
        for start in range(left, width - right, 12):
            draw.line([start, py, min(start + 6, width - right), py], fill=colour)
        draw.text((width - right - 200, legend_y), f"- - {label}", fill=colour)
        legend_y += 14
    for k, (label, (sx, sy)) in enumerate(series.items()):
        colour = COLOURS[k % (len(COLOURS) - 2)]
        points = [px(x, y) for x, y in zip(sx, sy, strict=True)]
        if len(points) > 1:
            draw.line(points, fill=colour, width=2)
        for x, y in points:
            draw.ellipse([x - 3, y - 3, x + 3, y + 3], fill=colour)
        draw.text((width - right - 200, legend_y), f"-o- {label}", fill=colour)
        legend_y += 14
    path.parent.mkdir(parents=True, exist_ok=True)
    image.save(path)
    return path


def real_score_curve(path: Path, curve: list[dict], x_key: str, episodes: int, title: str, xlabel: str) -> None:
    """A frozen-dream benchmark's learning curve: real Crafter score and return of `curve` rows against `x_key`,
    with the uniform-random score as a reference line."""
    xs = [c[x_key] for c in curve]
    line_plot(path, {f"real Crafter score % ({episodes} episodes)": (xs, [c["crafter_score"] for c in curve]),
                     "real return": (xs, [c["mean_return"] for c in curve])},
              title=title, xlabel=xlabel, ylabel="score % / return", hlines={"uniform random: 1.50%": 1.50})
