"""Render one frame of a sparsph run to a PNG, with ParaView.

Consumes a run folder written by `sparsph run` (or its `NAME.pvd`): the
collection `NAME.pvd`, the frame `NAME_FFFF.vtu` it lists (particles with
the point array `velocity`, field data `TIME`), the solids it lists beside
that frame as further parts (`NAME_solids.vtu`, static; `NAME_solids_FFFF.vtu`,
moving), and, when there is one, the newest checkpoint's header (the scene
as resolved) for the domain box, the lattice spacing and the direction of
gravity. With `--surface` it draws the free surface instead of the
particles: `NAME_surface_FFFF.vtu`, listed in `NAME_surface.pvd`, as
`sparsph surface DIR` writes them.

Produces one PNG: the particles as spheres of half the lattice spacing (or
the surface), coloured by speed (the magnitude of `velocity`, m/s) with a
colour bar, the solids in translucent grey, the outline of the domain box,
and a label with the run's name and the frame's time (s; ms below 10 ms).

Run it with ParaView's Python (5.11 tested), headless under a virtual X
server:

    xvfb-run -a pvpython tools/render.py out/dam_break --frame 30 --out dam.png

`--help` lists the options; write a negative number as `--azimuth=-45`
(pvpython rewrites a lone `-45` and warns). Errors (no such folder, no
frames, a frame out of range, a surface missing) are found before ParaView
is loaded and reported as `render.py: MESSAGE` with exit code 2; 0 means
the PNG was written. `python3 tools/render.py --help` works without
ParaView. Where the X server drops a connection now and then, pvpython
aborts with "bad X server connection": run it again.
"""

import argparse
import glob
import json
import math
import os
import re
import struct
import sys
import time
import xml.etree.ElementTree as ET

PROG = "render.py"

# Camera presets, (azimuth, elevation) in degrees. At azimuth 0 the camera
# looks horizontally across the domain's longest horizontal axis, which runs
# left to right on screen; a positive azimuth swings the camera towards that
# axis' far end, a positive elevation raises it.
VIEWS = {
    "iso": (-30.0, 25.0),
    "high": (-30.0, 50.0),
    "front": (0.0, 0.0),
    "side": (90.0, 0.0),
    "top": (0.0, 90.0),
}
# Vertical view angle of the camera (degrees).
VIEW_ANGLE = 30.0
# Width the colour bar takes at the right (bar, labels, title), pixels; and
# the height the label takes at the top.
BAR_PIXELS = 100
LABEL_PIXELS = 40

INK = [0.1, 0.1, 0.1]
SOLID_GREY = [0.55, 0.55, 0.57]
OUTLINE_GREY = [0.35, 0.35, 0.35]
PLAIN_WATER = [0.2, 0.45, 0.8]


class RenderError(Exception):
    """A problem with the input, reported as `render.py: MESSAGE`."""


def parse_args(argv):
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Render one frame of a sparsph run (a folder written by `sparsph run`, "
        "or its .pvd) to a PNG: particles as spheres coloured by speed with a colour bar "
        "(or the free surface, --surface), solids in translucent grey, the domain box and "
        "the time. Run with ParaView's Python: `xvfb-run -a pvpython tools/render.py RUN`.",
        epilog="Write negative numbers as --azimuth=-45. Exit codes: 0 the PNG was written, "
        "2 an error (named on stderr). Example: xvfb-run -a pvpython tools/render.py "
        "out/dam_break --frame 30 --out dam.png --azimuth=-45",
    )
    p.add_argument("run", help="run folder (holding NAME.pvd) or the .pvd file")
    p.add_argument(
        "--frame",
        type=int,
        default=-1,
        help="frame number: its place in the .pvd, 0 the initial state, negative from the "
        "end (default -1, the last)",
    )
    p.add_argument("--out", help="PNG to write (default RUN/NAME_FFFF.png)")
    p.add_argument("--size", default="1000x600", help="WIDTHxHEIGHT in pixels (default 1000x600)")
    p.add_argument(
        "--view",
        choices=list(VIEWS),
        default="iso",
        help="camera preset (default iso): front looks across the domain's longest "
        "horizontal axis, side along it, top down; high is iso from higher up",
    )
    p.add_argument("--azimuth", type=float, help="camera azimuth, degrees (replaces the preset's)")
    p.add_argument(
        "--elevation", type=float, help="camera elevation, degrees (replaces the preset's)"
    )
    p.add_argument(
        "--zoom", type=float, default=1.0, help="magnification after fitting (default 1)"
    )
    p.add_argument(
        "--fit",
        choices=["domain", "data"],
        default="domain",
        help="what the camera fits into the picture: the domain box (default) or the "
        "frame's fluid and solids",
    )
    p.add_argument(
        "--up",
        choices=["x", "y", "z", "-x", "-y", "-z"],
        help="axis that points up on screen (default: against gravity, read from the "
        "run's checkpoint; y without one)",
    )
    p.add_argument(
        "--range",
        nargs=2,
        type=float,
        metavar=("MIN", "MAX"),
        help="colour range of the speed, m/s (default 0 to the frame's maximum, rounded up)",
    )
    p.add_argument(
        "--colormap",
        default="Viridis (matplotlib)",
        help="ParaView colour map preset (default 'Viridis (matplotlib)')",
    )
    p.add_argument(
        "--radius",
        type=float,
        help="sphere radius, m (default half the lattice spacing: the checkpoint's, else "
        "the cube root of particle_mass / density)",
    )
    p.add_argument(
        "--surface",
        action="store_true",
        help="draw the free surface (NAME_surface_FFFF.vtu, from `sparsph surface DIR`) "
        "instead of the particles",
    )
    p.add_argument(
        "--domain",
        nargs=6,
        type=float,
        metavar=("X0", "Y0", "Z0", "X1", "Y1", "Z1"),
        help="domain box (m) for the outline and the camera (default: the checkpoint's; "
        "without one, no outline and the camera fits the data)",
    )
    p.add_argument("--no-outline", action="store_true", help="leave out the domain's outline")
    p.add_argument(
        "--solid-opacity", type=float, default=0.45, help="opacity of the solids (default 0.45)"
    )
    p.add_argument("--title", help="label before the time (default the run's name)")
    p.add_argument(
        "--colours",
        type=int,
        metavar="N",
        help="reduce the PNG to a palette of N colours (2-256) with Pillow, a third of the "
        "size or less, for pictures in documentation (default: full colour)",
    )
    # pvpython rewrites an argument such as `-45` into `--45` before the
    # script sees it (an old style of its own options); no option here is a
    # number, so such a word is a negative number.
    argv = [re.sub(r"^--(\d+\.?\d*(e-?\d+)?)$", r"-\1", a) for a in argv]
    args = p.parse_args(argv)

    size = re.fullmatch(r"(\d+)[xX](\d+)", args.size.strip())
    if not size or int(size.group(1)) < 200 or int(size.group(2)) < 120:
        p.error(f"--size must be WIDTHxHEIGHT, at least 200x120, got {args.size!r}")
    args.width, args.height = int(size.group(1)), int(size.group(2))
    if args.range is not None and not args.range[0] < args.range[1]:
        p.error(f"--range needs MIN < MAX, got {args.range[0]:g} {args.range[1]:g}")
    if args.radius is not None and not args.radius > 0:
        p.error(f"--radius must be > 0, got {args.radius:g}")
    if args.domain is not None and not all(args.domain[i] < args.domain[i + 3] for i in range(3)):
        p.error("--domain needs X0 < X1, Y0 < Y1 and Z0 < Z1")
    if not 0.0 <= args.solid_opacity <= 1.0:
        p.error(f"--solid-opacity must be in [0, 1], got {args.solid_opacity:g}")
    if args.colours is not None and not 2 <= args.colours <= 256:
        p.error(f"--colours must be in 2-256, got {args.colours}")
    if not args.zoom > 0:
        p.error(f"--zoom must be > 0, got {args.zoom:g}")
    return args


# ------------------------------------------------------------------ the input


def find_pvd(run):
    """The run's folder and its collection: the one `.pvd` in the folder that
    is not a `_surface.pvd`."""
    if os.path.isfile(run):
        if not run.endswith(".pvd"):
            raise RenderError(f"{run} is neither a run folder nor a .pvd collection")
        path = os.path.abspath(run)
        return os.path.dirname(path), path
    if not os.path.isdir(run):
        raise RenderError(f"no such run folder or .pvd: {run}")
    pvds = sorted(
        f for f in glob.glob(os.path.join(glob.escape(run), "*.pvd"))
        if not f.endswith("_surface.pvd")
    )
    if not pvds:
        raise RenderError(f"{run} holds no .pvd collection: not a sparsph run folder")
    if len(pvds) > 1:
        names = ", ".join(os.path.basename(f) for f in pvds)
        raise RenderError(f"{run} holds {len(pvds)} collections ({names}): name the one to render")
    return os.path.abspath(run), os.path.abspath(pvds[0])


def read_pvd(path):
    """The frames of a collection, as (time, file, [files of further parts]),
    files as absolute paths: a DataSet of part 0 (or of no part) is a frame,
    the DataSets of other parts that follow it are listed with it, as
    sparsph's `io::series` writes them (the solids)."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as e:
        raise RenderError(f"cannot read {path}: {e}")
    collection = root.find("Collection")
    if collection is None:
        raise RenderError(f"{path} is not a ParaView collection: no <Collection> element")
    folder = os.path.dirname(path)
    frames = []
    for n, dataset in enumerate(collection.findall("DataSet"), start=1):
        file, step = dataset.get("file"), dataset.get("timestep")
        if file is None or step is None:
            raise RenderError(f"{path}: DataSet {n} has no file or no timestep")
        try:
            t = float(step)
        except ValueError:
            raise RenderError(f"{path}: DataSet {n} has timestep={step!r}, not a number")
        full = os.path.join(folder, file)
        if dataset.get("part", "0").strip() == "0":
            frames.append((t, full, []))
        elif frames:
            frames[-1][2].append(full)
        else:
            raise RenderError(f"{path}: DataSet {n} (`{file}`) of a part > 0 precedes every frame")
    return frames


def pick_frame(frames, number, pvd):
    """The index of frame `number` (negative: from the end)."""
    n = len(frames)
    if n == 0:
        raise RenderError(f"{pvd} lists no frames")
    k = number + n if number < 0 else number
    if not 0 <= k < n:
        raise RenderError(
            f"frame {number} is out of range: {os.path.basename(pvd)} lists {n} frames (0-{n - 1})"
        )
    return k


def file_number(file):
    """FFFF of `..._FFFF.vtu`, or None."""
    m = re.search(r"_(\d+)\.vtu$", file)
    return int(m.group(1)) if m else None


def surface_file(folder, name, frame_time, frame_file):
    """The surface of the frame: the entry of `NAME_surface.pvd` with the
    frame's number (else its time), or `NAME_surface_FFFF.vtu` without a
    collection."""
    number = file_number(frame_file)
    pvd = os.path.join(folder, f"{name}_surface.pvd")
    hint = f"`sparsph surface {folder}`"
    if number is not None:
        hint = f"`sparsph surface {folder} --frames {number}`"
    if os.path.isfile(pvd):
        entries = read_pvd(pvd)
        for _, f, _ in entries:
            if number is not None and file_number(f) == number:
                return existing(f, pvd)
        for t, f, _ in entries:
            if abs(t - frame_time) <= 1e-9 * max(1.0, abs(frame_time)):
                return existing(f, pvd)
        raise RenderError(
            f"{os.path.basename(pvd)} has no surface of frame {number} (t = {frame_time:g} s): "
            f"run {hint}"
        )
    if number is not None:
        f = os.path.join(folder, f"{name}_surface_{number:04d}.vtu")
        if os.path.isfile(f):
            return f
    raise RenderError(f"{folder} holds no surface ({name}_surface.pvd): run {hint} first")


def existing(file, pvd):
    if not os.path.isfile(file):
        raise RenderError(f"{os.path.basename(pvd)} lists {os.path.basename(file)}: no such file")
    return file


def checkpoint_scene(folder, name):
    """The scene recorded in the newest readable checkpoint
    `NAME_checkpoint_FFFF.bin` (a dict; empty without one). The layout is
    `src/io/checkpoint.rs`'s: 8 bytes magic, u32 version, u64 length of the
    JSON header that follows; only the header is read."""
    pattern = os.path.join(glob.escape(folder), f"{glob.escape(name)}_checkpoint_*.bin")
    for path in sorted(glob.glob(pattern), reverse=True):
        try:
            with open(path, "rb") as f:
                head = f.read(20)
                if len(head) < 20 or head[:8] != b"SPHCKPT\0":
                    continue
                (length,) = struct.unpack("<Q", head[12:20])
                if length > 1 << 26:
                    continue
                scene = json.loads(f.read(length)).get("scene")
                if isinstance(scene, dict):
                    return scene
        except (OSError, ValueError, UnicodeDecodeError):
            continue
    return {}


def scene_domain(scene):
    """(x0, y0, z0, x1, y1, z1) of the scene's domain, or None."""
    try:
        d = scene["domain"]
        return [float(c) for c in d["min"]] + [float(c) for c in d["max"]]
    except (KeyError, TypeError, ValueError):
        return None


def scene_up(choice, scene):
    """The unit vector that points up: `--up`, else against gravity, else +y."""
    if choice:
        sign = -1.0 if choice.startswith("-") else 1.0
        return [sign if "xyz"[j] == choice[-1] else 0.0 for j in range(3)]
    try:
        up = unit([-float(c) for c in scene["gravity"]])
    except (KeyError, TypeError, ValueError):
        up = None
    return up or [0.0, 1.0, 0.0]


# --------------------------------------------------------------- the geometry


def unit(v):
    n = math.sqrt(dot(v, v))
    return [c / n for c in v] if n > 0 else None


def dot(a, b):
    return sum(x * y for x, y in zip(a, b))


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def union(bounds):
    """The box around VTK bounds (xmin, xmax, ymin, ymax, zmin, zmax) as
    (x0, y0, z0, x1, y1, z1); None when every one is empty."""
    full = [b for b in bounds if b and b[0] <= b[1]]
    if not full:
        return None
    return [min(b[2 * i] for b in full) for i in range(3)] + [
        max(b[2 * i + 1] for b in full) for i in range(3)
    ]


def view_direction(up, box, azimuth, elevation):
    """The unit vector from the scene towards the camera, and the view-up.

    At azimuth 0 and elevation 0 the camera looks horizontally across the
    box's longest horizontal axis (`right`), so that axis runs left to right:
    the camera sits on `right x up`."""
    best = None
    for i in range(3):
        axis = [1.0 if j == i else 0.0 for j in range(3)]
        across = [a - dot(axis, up) * u for a, u in zip(axis, up)]
        length = math.sqrt(dot(across, across))
        if length < 1e-6:
            continue
        score = (box[i + 3] - box[i]) * length
        if best is None or score > best[0] * (1 + 1e-9):
            best = (score, unit(across))
    right = best[1]
    towards = cross(right, up)
    a, e = math.radians(azimuth), math.radians(elevation)
    level = [math.cos(a) * t + math.sin(a) * r for t, r in zip(towards, right)]
    back = [math.cos(e) * h + math.sin(e) * u for h, u in zip(level, up)]
    if abs(elevation) < 89.0:
        view_up = up
    else:
        view_up = [-c for c in level] if elevation > 0 else level
    return back, view_up


def fit_camera(box, back, view_up, aspect, usable, zoom):
    """Focal point and position of a perspective camera (VIEW_ANGLE) looking
    along -`back` that shows the 8 corners of `box` as large as fits into
    the `usable` rectangle (x0, x1, y0, y1 in normalised device coordinates,
    -1 to 1) and centred in it, then `zoom` times larger about its centre.

    A few fixed-point passes: scale the distance by how much too large the
    projection is, shift the camera sideways by how far off-centre it is."""
    up = unit([u - dot(view_up, back) * b for u, b in zip(view_up, back)])
    right = cross(up, back)
    centre = [(box[i] + box[i + 3]) / 2 for i in range(3)]
    corners = [
        [(box[i + 3] if (n >> i) & 1 else box[i]) - centre[i] for i in range(3)] for n in range(8)
    ]
    local = [(dot(c, right), dot(c, up), dot(c, back)) for c in corners]
    ty = math.tan(math.radians(VIEW_ANGLE) / 2)
    tx = ty * aspect
    x0, x1, y0, y1 = usable
    mid_x, mid_y = (x0 + x1) / 2, (y0 + y1) / 2
    half_x, half_y = zoom * (x1 - x0) / 2, zoom * (y1 - y0) / 2
    reach = max(math.sqrt(dot(c, c)) for c in corners) or 1.0
    nearest = max(z for _, _, z in local)

    def project(sx, sy, dist):
        xs = [(x - sx) / ((dist - z) * tx) for x, _, z in local]
        ys = [(y - sy) / ((dist - z) * ty) for _, y, z in local]
        return xs, ys

    sx, sy, dist = 0.0, 0.0, 4 * reach / ty
    for _ in range(60):
        xs, ys = project(sx, sy, dist)
        scale = max((max(xs) - min(xs)) / (2 * half_x), (max(ys) - min(ys)) / (2 * half_y))
        dist = max(dist * scale, nearest + 0.05 * reach)
        xs, ys = project(sx, sy, dist)
        sx += ((max(xs) + min(xs)) / 2 - mid_x) * dist * tx
        sy += ((max(ys) + min(ys)) / 2 - mid_y) * dist * ty
    focal = [c + sx * r + sy * u for c, r, u in zip(centre, right, up)]
    position = [f + dist * b for f, b in zip(focal, back)]
    return focal, position


def time_label(t):
    """A frame's time for the label: seconds to the millisecond, or below
    10 ms (a drop's impact) milliseconds to the hundredth."""
    if 0 < abs(t) < 0.01:
        return f"{t * 1e3:.2f} ms"
    return f"{t:.3f} s"


def nice_ceiling(x):
    """The smallest of 1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 times a power of ten
    that is at least x (1 for x <= 0)."""
    if not x > 0:
        return 1.0
    k = math.floor(math.log10(x))
    for m in (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10):
        if m * 10.0**k >= x * (1 - 1e-9):
            return m * 10.0**k
    return 10.0 ** (k + 1)


# ------------------------------------------------------------------ rendering


def particle_radius(scene, reader):
    """Half the lattice spacing: the scene's, else the cube root of a
    particle's volume, particle_mass / (the middle of the density range)."""
    spacing = scene.get("spacing")
    if isinstance(spacing, (int, float)) and spacing > 0:
        return 0.5 * spacing
    if "particle_mass" in reader.FieldData.keys() and "density" in reader.PointData.keys():
        mass = reader.FieldData["particle_mass"].GetRange(0)[0]
        low, high = reader.PointData["density"].GetRange(0)
        if mass > 0 and low + high > 0:
            return 0.5 * (2 * mass / (low + high)) ** (1.0 / 3.0)
    raise RenderError(
        "cannot tell the particle spacing (no checkpoint, no particle_mass): pass --radius"
    )


def show_speed(pv, view, shown, reader, args):
    """Colours `shown` by the magnitude of `velocity` and adds the colour bar."""
    pv.ColorBy(shown, ("POINTS", "velocity", "Magnitude"))
    lut = pv.GetColorTransferFunction("velocity")
    lut.ApplyPreset(args.colormap, True)
    if args.range:
        low, high = args.range
    else:
        low, high = 0.0, nice_ceiling(reader.PointData["velocity"].GetRange(-1)[1])
    lut.AutomaticRescaleRangeMode = "Never"
    lut.RescaleTransferFunction(low, high)
    pv.GetOpacityTransferFunction("velocity").RescaleTransferFunction(low, high)
    bar = pv.GetScalarBar(lut, view)
    bar.Title = "speed (m/s)"
    bar.ComponentTitle = ""
    bar.TitleColor = INK
    bar.LabelColor = INK
    bar.TitleBold = 0
    bar.TitleFontSize = 16
    bar.LabelFontSize = 14
    bar.WindowLocation = "Any Location"
    bar.Orientation = "Vertical"
    bar.Position = [1.0 - BAR_PIXELS / args.width, 0.12]
    bar.ScalarBarLength = 0.7
    bar.ScalarBarThickness = 14
    bar.AutomaticLabelFormat = 0
    span = high - low
    bar.LabelFormat = "%-.0f" if span >= 10 else "%-.1f" if span >= 1 else "%-.2f"
    bar.RangeLabelFormat = bar.LabelFormat
    bar.Visibility = 1


def show_fluid(pv, view, fluid_file, scene, args):
    """The particles as spheres (or the surface), coloured by speed. Returns
    the reader, whether it was coloured by speed, and its point count."""
    reader = pv.XMLUnstructuredGridReader(FileName=[fluid_file])
    reader.UpdatePipeline()
    count = reader.GetDataInformation().GetNumberOfPoints()
    if args.surface:
        smooth = pv.GenerateSurfaceNormals(Input=pv.ExtractSurface(Input=reader))
        shown = pv.Show(smooth, view)
        shown.SetRepresentationType("Surface")
        shown.Specular = 0.3
    else:
        shown = pv.Show(reader, view)
        shown.SetRepresentationType("Point Gaussian")
        shown.ShaderPreset = "Sphere"
        shown.GaussianRadius = args.radius or particle_radius(scene, reader)
    coloured = "velocity" in reader.PointData.keys() and count > 0
    if coloured:
        show_speed(pv, view, shown, reader, args)
    else:
        shown.ColorArrayName = ["POINTS", ""]
        shown.AmbientColor = PLAIN_WATER
        shown.DiffuseColor = PLAIN_WATER
    return reader, coloured, count


def show_solids(pv, view, files, opacity):
    """The solids' surfaces in translucent grey; returns their VTK bounds."""
    bounds = []
    for f in files:
        reader = pv.XMLUnstructuredGridReader(FileName=[f])
        reader.UpdatePipeline()
        shown = pv.Show(reader, view)
        shown.SetRepresentationType("Surface")
        shown.ColorArrayName = ["CELLS", ""]
        shown.AmbientColor = SOLID_GREY
        shown.DiffuseColor = SOLID_GREY
        shown.Opacity = opacity
        shown.Specular = 0.2
        bounds.append(reader.GetDataInformation().GetBounds())
    return bounds


def show_outline(pv, view, box):
    source = pv.Box(
        XLength=box[3] - box[0],
        YLength=box[4] - box[1],
        ZLength=box[5] - box[2],
        Center=[(box[i] + box[i + 3]) / 2 for i in range(3)],
    )
    shown = pv.Show(source, view)
    shown.SetRepresentationType("Outline")
    shown.ColorArrayName = ["POINTS", ""]
    shown.AmbientColor = OUTLINE_GREY
    shown.DiffuseColor = OUTLINE_GREY
    shown.LineWidth = 1.5


def show_label(pv, view, text):
    shown = pv.Show(pv.Text(Text=text), view)
    shown.WindowLocation = "Upper Left Corner"
    shown.FontSize = 18
    shown.Color = INK


def render(args):
    started = time.monotonic()
    folder, pvd = find_pvd(args.run)
    name = os.path.basename(pvd)[: -len(".pvd")]
    frames = read_pvd(pvd)
    k = pick_frame(frames, args.frame, pvd)
    frame_time, frame_file, solid_files = frames[k]
    for f in [frame_file] + solid_files:
        existing(f, pvd)
    fluid_file = surface_file(folder, name, frame_time, frame_file) if args.surface else frame_file
    suffix = "_surface" if args.surface else ""
    out = args.out or os.path.join(folder, f"{name}_{k:04d}{suffix}.png")
    if not os.path.isdir(os.path.dirname(os.path.abspath(out))):
        raise RenderError(f"cannot write {out}: its folder does not exist")
    scene = checkpoint_scene(folder, name)
    if args.colours is not None:
        try:
            import PIL.Image  # noqa: F401
        except ImportError:
            raise RenderError("--colours needs Pillow (Debian: python3-pil) in pvpython's Python")

    try:
        import paraview.simple as pv
    except ImportError:
        raise RenderError(
            "ParaView's Python is not available: run this with pvpython "
            "(`xvfb-run -a pvpython tools/render.py ...`)"
        )
    pv._DisableFirstRenderCameraReset()
    view = pv.CreateView("RenderView")
    view.ViewSize = [args.width, args.height]
    view.UseColorPaletteForBackground = 0
    view.BackgroundColorMode = "Single Color"
    view.Background = [1.0, 1.0, 1.0]
    view.OrientationAxesVisibility = 1
    view.OrientationAxesLabelColor = INK
    view.UseFXAA = 1

    reader, coloured, count = show_fluid(pv, view, fluid_file, scene, args)
    solid_bounds = show_solids(pv, view, solid_files, args.solid_opacity)
    data_box = union([reader.GetDataInformation().GetBounds()] + solid_bounds)
    domain = args.domain or scene_domain(scene)
    if domain is None and data_box is None:
        raise RenderError(f"frame {k} is empty and the run has no checkpoint: pass --domain")
    if domain is not None and not args.no_outline:
        show_outline(pv, view, domain)
    label_time = frame_time
    if "TIME" in reader.FieldData.keys():
        label_time = reader.FieldData["TIME"].GetRange(0)[0]
    title = name if args.title is None else args.title
    show_label(pv, view, f"{title}   t = {time_label(label_time)}".strip())

    preset_azimuth, preset_elevation = VIEWS[args.view]
    azimuth = preset_azimuth if args.azimuth is None else args.azimuth
    elevation = preset_elevation if args.elevation is None else args.elevation
    use_data = domain is None or (args.fit == "data" and data_box is not None)
    fit = data_box if use_data else domain
    back, view_up = view_direction(scene_up(args.up, scene), domain or fit, azimuth, elevation)
    # The free part of the picture (normalised device coordinates): the
    # colour bar takes the right, the label the top.
    right_edge = 1.0 - 2.0 * (BAR_PIXELS + 20) / args.width if coloured else 0.96
    usable = (-0.96, right_edge, -0.94, 1.0 - 2.0 * LABEL_PIXELS / args.height)
    focal, position = fit_camera(fit, back, view_up, args.width / args.height, usable, args.zoom)
    camera = view.GetActiveCamera()
    camera.SetViewAngle(VIEW_ANGLE)
    camera.SetFocalPoint(*focal)
    camera.SetPosition(*position)
    camera.SetViewUp(*view_up)
    view.CenterOfRotation = focal

    pv.SaveScreenshot(
        out,
        view,
        ImageResolution=[args.width, args.height],
        TransparentBackground=0,
        CompressionLevel=9,
    )
    if args.colours is not None:
        reduce_colours(out, args.colours)
    what = "the surface" if args.surface else f"{count} particles"
    print(
        f"{PROG}: wrote {out}: frame {k} of {len(frames)} (t = {label_time:.6g} s, {what}, "
        f"{len(solid_files)} solid files), {args.width}x{args.height}, "
        f"{time.monotonic() - started:.1f} s"
    )


def reduce_colours(png, colours):
    """Rewrites `png` with a palette of `colours` colours: libimagequant's
    (dithered, so the colour bar stays smooth) where Pillow has it, else an
    octree's."""
    import PIL.Image
    from PIL import features

    if features.check("libimagequant"):
        method = PIL.Image.Quantize.LIBIMAGEQUANT
    else:
        method = PIL.Image.Quantize.FASTOCTREE
    with PIL.Image.open(png) as image:
        reduced = image.convert("RGB").quantize(colours, method=method)
    reduced.save(png, optimize=True)


def main(argv):
    args = parse_args(argv)
    try:
        render(args)
    except RenderError as e:
        print(f"{PROG}: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    code = main(sys.argv[1:])
    # pvpython 5.11 crashes in its teardown when sys.exit() is called once
    # paraview.simple is loaded; so a success ends normally, a failure skips
    # the teardown.
    if code:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
