"""
Geometry of the Rerun views: film images at physical size, their colour scales, the 3-D skirt.

A film view's 2-D space is millimetres on the skirt: x along the circumference
(radius * theta, the thrust land, then the anti-thrust land, side by side), y down
the skirt from its top. Each image pixel is scaled to its grid cell (Transform3D),
so a land shows at its real aspect; a colour scale with the range and unit sits
to its right, land names above, the axial extent on the left.
"""

from dataclasses import dataclass

import numpy as np
import rerun as rr

COLOUR_SCALE_ROWS = 64
LABEL_COLOUR = (235, 235, 235)
BACKGROUND = (40, 40, 46)       # of the film and skirt views; the land edges in it


def land_gaps(theta_rad):
    """Return the indices i where theta jumps from one land to the next (i to i + 1)."""
    step = np.diff(theta_rad)
    if step.size == 0:
        return step.astype(int)
    return np.flatnonzero(step > 1.5 * np.min(step))


@dataclass(frozen=True)
class FilmLayout:
    """Pixel size [mm] and extent [mm] of a film image, and where its parts go."""

    cell_width_mm: float
    cell_height_mm: float
    width_mm: float
    height_mm: float
    land_edges_mm: tuple

    @classmethod
    def of_grid(cls, theta_rad, axial_position_m, radius_m):
        """Cell size from the grid spacing: radius * dtheta by the axial step."""
        theta = np.asarray(theta_rad, float)
        axial = np.asarray(axial_position_m, float)
        steps = np.delete(np.diff(theta), land_gaps(theta))
        dtheta = float(np.median(steps)) if steps.size else 1.0
        dy = float(np.median(np.diff(axial))) if axial.size > 1 else 1e-3
        cell_w, cell_h = radius_m * dtheta * 1e3, dy * 1e3
        edges = tuple(float((i + 1) * cell_w) for i in land_gaps(theta))
        return cls(cell_w, cell_h, cell_w * theta.size, cell_h * axial.size, edges)

    @property
    def scale_x_mm(self):
        """Left edge of the colour scale."""
        return self.width_mm * 1.06

    @property
    def scale_width_mm(self):
        """Width of the colour scale."""
        return self.width_mm * 0.06

    def bounds(self):
        """(x_range, y_range) of the view: image, scale and labels with a margin."""
        w, h = self.width_mm, self.height_mm
        return (-0.45 * w, self.scale_x_mm + self.scale_width_mm + 0.45 * w), \
            (-0.3 * h, 1.45 * h)


def film_view_entities(layout, theta_rad, axial_position_m, display_range, unit, colormap):
    """
    Return [(entity path below the view, archetypes)] of one film view's static parts.

    'image' gets its pixel scale (the image itself is logged per step), 'colour_scale'
    a gradient from the top of display_range (top) to its bottom, placed right of
    the image, 'labels' the land names, the axial extent and the scale's values.
    """
    deg = np.degrees(np.asarray(theta_rad, float))
    axial_mm = np.asarray(axial_position_m, float) * 1e3
    lo, hi = display_range
    gradient = np.linspace(hi, lo, COLOUR_SCALE_ROWS, dtype=np.float32)[:, None]
    w, h = layout.width_mm, layout.height_mm
    starts = [0.0, *layout.land_edges_mm]
    ends = [*layout.land_edges_mm, w]
    bounds = np.split(deg, land_gaps(np.asarray(theta_rad, float)) + 1)
    names = ('thrust land', 'anti-thrust land') if len(bounds) == 2 else \
        tuple(f'land {i + 1}' for i in range(len(bounds)))
    # Land names alternate above and below the image, so their chips never overlap.
    positions = [((a + b) / 2, -0.12 * h if i % 2 == 0 else 1.12 * h)
                 for i, (a, b) in enumerate(zip(starts, ends))]
    texts = [f'{name} {land[0]:.1f}-{land[-1]:.1f} deg' for name, land in zip(names, bounds)]
    positions += [(-0.2 * w, 0.0), (-0.2 * w, h)]
    texts += [f'{axial_mm[0]:.0f} mm', f'{axial_mm[-1]:.1f} mm']
    x_label = layout.scale_x_mm + layout.scale_width_mm + 0.2 * w
    positions += [(x_label, 0.0), (x_label, h / 2), (x_label, h)]
    texts += [f'{hi:.3g} {unit}', f'{(lo + hi) / 2:.3g}', f'{lo:.3g} {unit}']
    edges = [[(x, 0.0), (x, h)] for x in layout.land_edges_mm]
    parts = [
        ('image', [rr.Transform3D(scale=[layout.cell_width_mm, layout.cell_height_mm, 1.0])]),
        ('colour_scale', [rr.Transform3D(translation=[layout.scale_x_mm, 0.0, 0.0],
                                         scale=[layout.scale_width_mm,
                                                h / COLOUR_SCALE_ROWS, 1.0]),
                          rr.DepthImage(gradient, meter=1.0, colormap=colormap,
                                        depth_range=display_range)]),
        ('labels', [rr.Points2D(positions, labels=texts, radii=0.01, colors=LABEL_COLOUR,
                                show_labels=True)]),
    ]
    if edges:
        parts.append(('land_edges', [rr.LineStrips2D(edges, colors=BACKGROUND,
                                                     radii=0.05 * layout.cell_width_mm)]))
    return parts


def skirt_mesh(theta_rad, axial_position_m, radius_m):
    """
    Mirrored skirt surface: vertex positions, triangles, normals, each vertex's field index.

    Normals point radially outwards, so the viewer lights the surface instead of
    drawing it flat and dark.
    """
    gap = land_gaps(theta_rad)
    lands = np.split(np.arange(len(theta_rad)), gap + 1)
    n_axial = len(axial_position_m)
    positions, normals, triangles, columns = [], [], [], []
    start = 0
    for side in (1.0, -1.0):             # theta and its mirror image about the thrust plane
        for land in lands:
            th = side * theta_rad[land]
            t, z = np.meshgrid(th, -axial_position_m)   # rows = axial, like the fields
            radial = np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], -1).reshape(-1, 3)
            positions.append(radial * radius_m + np.stack(
                [np.zeros(z.size), np.zeros(z.size), z.ravel()], -1))
            normals.append(radial)
            columns.append((np.arange(n_axial)[:, None] * len(theta_rad) + land).ravel())
            w = len(land)
            i, j = np.meshgrid(np.arange(n_axial - 1), np.arange(w - 1), indexing='ij')
            a = (start + i * w + j).ravel()
            triangles += [np.stack([a, a + 1, a + w], 1), np.stack([a + 1, a + w + 1, a + w], 1)]
            start += n_axial * w
    return (np.concatenate(positions), np.concatenate(triangles).astype(np.uint32),
            np.concatenate(normals), np.concatenate(columns))


def skirt_eye(axial_position_m, radius_m):
    """(camera position, look target) [m] that frame the whole skirt, looking at thrust."""
    length = float(np.max(axial_position_m)) if len(axial_position_m) else radius_m
    target = (0.0, 0.0, -length / 2)
    return (2.0 * radius_m, -1.5 * radius_m, 0.6 * length), target
