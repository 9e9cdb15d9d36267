"""CarRacing-v3 with a faster state-pixel render and the same pixels.

Gymnasium's CarRacing draws every step about 800 grass and road polygons through Python: each
polygon is rotated vertex by vertex with ``pygame.math.Vector2`` and tested against the screen
one vertex at a time, and a font is loaded anew for the score. Here the polygons are kept as
one array per track, transformed and clipped with numpy in one go (the same arithmetic, so the
same float coordinates reach ``pygame.gfxdraw``), and the font is loaded once. Only the
``state_pixels`` render (the observation) is replaced; no window is opened. The tests check
the frames equal stock CarRacing-v3's, pixel for pixel.
"""

from __future__ import annotations

import math

import numpy as np
import pygame
from gymnasium.envs.box2d import car_racing as cr
from pygame import gfxdraw

_EPS = 1e-6  # pygame.math.Vector2's default epsilon for its right-angle special case


class FastCarRacing(cr.CarRacing):
    """``CarRacing`` whose ``state_pixels`` render is vectorised; see the module docstring."""

    _font = None

    def reset(self, *, seed=None, options=None):
        """As CarRacing's, in a new Box2D world: an episode then depends on its track alone,
        not on the episodes simulated before it (so a resumed run replays it exactly)."""
        import Box2D

        self._destroy()
        self.world = Box2D.b2World((0, 0), contactListener=self.contactListener_keepref)
        return super().reset(seed=seed, options=options)

    def _polygons(self):
        """Grass then road polygons of this track as one (P, 4, 2) array (built once a track)."""
        key = id(self.road_poly), len(self.road_poly)
        if getattr(self, "_poly_key", None) != key:
            g = cr.GRASS_DIM
            grass = [
                [(g * x + g, g * y), (g * x, g * y), (g * x, g * y + g), (g * x + g, g * y + g)]
                for x in range(-20, 20, 2)
                for y in range(-20, 20, 2)
            ]
            road = [[(p[0], p[1]) for p in poly] for poly, _ in self.road_poly]
            self._poly_arr = np.array(grass + road, dtype=np.float64).reshape(-1, 4, 2)
            self._n_grass = len(grass)
            self._poly_key = key
        return self._poly_arr

    def _render_road(self, zoom, translation, angle):
        a = math.fmod(angle, 2 * math.pi)
        if a < 0:
            a += 2 * math.pi
        if math.fmod(a + _EPS, math.pi / 2) < 2 * _EPS:  # pygame's exact right-angle path
            return super()._render_road(zoom, translation, angle)
        b = cr.PLAYFIELD
        field = [(b, b), (b, -b), (-b, -b), (-b, b)]
        self._draw_colored_polygon(
            self.surf, field, self.bg_color, zoom, translation, angle, clip=False
        )
        P = self._polygons()
        c, s = math.cos(a), math.sin(a)
        x = (c * P[..., 0] - s * P[..., 1]) * zoom + translation[0]
        y = (s * P[..., 0] + c * P[..., 1]) * zoom + translation[1]
        m = cr.MAX_SHAPE_DIM
        inside = (x >= -m) & (x <= cr.WINDOW_W + m) & (y >= -m) & (y <= cr.WINDOW_H + m)
        visible = np.flatnonzero(inside.any(axis=1))
        xy = np.stack([x, y], axis=-1)
        grass_color = self.grass_color
        for i in visible:
            if i < self._n_grass:
                color = grass_color
            else:
                color = [int(v) for v in self.road_poly[i - self._n_grass][1]]
            poly = [tuple(v) for v in xy[i].tolist()]
            gfxdraw.aapolygon(self.surf, poly, color)
            gfxdraw.filled_polygon(self.surf, poly, color)

    def _render(self, mode: str):
        if mode != "state_pixels" or "t" not in self.__dict__:
            return super()._render(mode)
        pygame.font.init()
        W, H = cr.WINDOW_W, cr.WINDOW_H
        self.surf = pygame.Surface((W, H))
        angle = -self.car.hull.angle
        zoom = 0.1 * cr.SCALE * max(1 - self.t, 0) + cr.ZOOM * cr.SCALE * min(self.t, 1)
        scroll_x = -(self.car.hull.position[0]) * zoom
        scroll_y = -(self.car.hull.position[1]) * zoom
        trans = pygame.math.Vector2((scroll_x, scroll_y)).rotate_rad(angle)
        trans = (W / 2 + trans[0], H / 4 + trans[1])
        self._render_road(zoom, trans, angle)
        self.car.draw(self.surf, zoom, trans, angle, False)
        self.surf = pygame.transform.flip(self.surf, False, True)
        self._render_indicators(W, H)
        if FastCarRacing._font is None:
            FastCarRacing._font = pygame.font.Font(pygame.font.get_default_font(), 42)
        text = FastCarRacing._font.render(f"{self.reward:04.0f}", True, (255, 255, 255), (0, 0, 0))
        rect = text.get_rect()
        rect.center = (60, H - H * 2.5 / 40.0)
        self.surf.blit(text, rect)
        return self._create_image_array(self.surf, (cr.STATE_W, cr.STATE_H))
