"""The CPU-thread partition and the dense cell lists of ``Screener`` (a mixin: it uses the screener's
``wp``, ``device``, ``threads``, ``_buffer``, ``config`` and the kernels of ``kernels/cells.py``).

Partition (CPU; a Warp CPU launch runs on one core): the swept spheres by object ranges, the cell
queries by ranges of sorted points (neighbours in space, so each thread reads a compact part of the
cell lists), the co-moving queries by interleaved points, the closest approach by even ranges of the
candidate list; every range has its own counters and output buffers (CPU atomics are plain adds).
The population statistics by block ranges, the grid inputs by whole intervals (their wide-shell
counters are per interval), the cell keys by point ranges. The hash-grid build and the radix sort
are single calls.
"""

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..kernels import ids
from ..stepping import cpu_threads

PART_MIN = 4096
"""Fewest launch indices per CPU thread (smaller launches run on one thread)."""


class ScreenParts:
    # -- CPU threads -------------------------------------------------------------------------------
    def _parts(self, total, least=PART_MIN):
        """Ranges [(a, b)] of launch indices, one per CPU thread (one Warp CPU launch runs on one core;
        CUDA: one range), each of at least ``least`` indices (a smaller value for launches of a few
        heavy indices: blocks, intervals). Each range gets its own counters and output buffers (CPU
        atomics are plain adds, so threads never share a counter)."""
        workers = 1 if self.device.is_cuda else (self.threads or cpu_threads())
        if workers == 1 or total < 2 * least:
            return [(0, total)]
        bounds = np.linspace(0, total, workers + 1).astype(int)
        return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]

    def _interval_parts(self, m, n):
        """Point ranges [(a n, b n)] of whole intervals, one per CPU thread (launches with per-interval
        counters: CPU atomics are plain adds, so two threads never count into one interval)."""
        if m * n < 2 * PART_MIN:
            return [(0, m * n)]
        return [(a * n, b * n) for a, b in self._parts(m, least=1)]

    def _run_parts(self, fn, parts):
        """fn(k, a, b) for every part, in parallel threads when there are several (Warp releases the GIL)."""
        if len(parts) == 1:
            fn(0, *parts[0])
            return
        if self._pool is None or self._pool._max_workers < len(parts):
            self._pool = ThreadPoolExecutor(max_workers=len(parts))
        for f in [self._pool.submit(fn, k, a, b) for k, (a, b) in enumerate(parts)]:
            f.result()

    def _population_stats(self, centre, hull, radial, bounding_radius, n, total):
        """Bounding box, reach, hull and radius maxima, radial span and typical radial width of the points
        (``ids.STAT_*``): block statistics on every CPU thread (block ranges), folded in a fixed order."""
        wp = self.wp
        block = max(256, -(-total // 2048))
        n_blocks = -(-total // block)
        blocks = self._buffers.get("stat_blocks")
        n_stats = ids.STAT_COUNT
        if blocks is None or blocks.shape[0] < n_blocks:
            blocks = wp.empty((n_blocks, n_stats), dtype=wp.float64, device=self.device)
            self._buffers["stat_blocks"] = blocks
        stats = self._buffer("stats", n_stats, wp.float64)

        def run(_k, lo, hi):
            wp.launch(self.k.sphere_stats_blocks, dim=hi - lo,
                      inputs=[bounding_radius, centre, hull, radial, n, total, block, lo, blocks], device=self.device)

        self._run_parts(run, self._parts(n_blocks, least=2))
        wp.launch(self.k.sphere_stats_reduce, dim=1, inputs=[blocks, n_blocks, stats], device=self.device)
        s = stats.numpy()[:n_stats].copy()  # (a view of the buffer on the CPU: the next call rewrites it)
        active = max(s[ids.STAT_ACTIVE], 1.0)
        return {"lo": s[ids.STAT_LO:ids.STAT_LO + 3], "hi": s[ids.STAT_HI:ids.STAT_HI + 3],
                "mean_reach": s[ids.STAT_REACH_SUM] / active, "hull_max": s[ids.STAT_HULL_MAX],
                "bounding_radius_max": s[ids.STAT_BOUNDING_RADIUS_MAX], "active": int(s[ids.STAT_ACTIVE]),
                "radial_min": s[ids.STAT_RADIAL_MIN], "radial_max": s[ids.STAT_RADIAL_MAX],
                "typical_radial_width": math.exp(s[ids.STAT_LOG_WIDTH_SUM] / active)}

    def _interleaved(self, total, parts):
        """Query order for CPU threads: part k takes every len(parts)-th point (a co-moving cloud of
        consecutive ids, or a dense interval, is shared evenly instead of landing on one thread)."""
        key = (total, len(parts))
        if getattr(self, "_interleave_key", None) != key:
            host = np.concatenate([np.arange(k, total, len(parts), dtype=np.int32) for k in range(len(parts))])
            self._interleave = self.wp.array(host, dtype=self.wp.int32, device=self.device)
            self._interleave_key = key
            sizes = [len(range(k, total, len(parts))) for k in range(len(parts))]
            self._interleave_parts = [(int(a), int(a + b)) for a, b in zip(np.cumsum([0] + sizes[:-1]), sizes)]
        return self._interleave, self._interleave_parts

    # -- dense cell lists ------------------------------------------------------------------------------
    def _cell_layout(self, pop, groups, total, factor=None, budget=None):
        """Cell edge [m] and dims of the cell lists: ``cells_factor`` typical swept radii, grown until the
        table (groups = intervals x shells, times cells) holds at most max(cells_budget total, 2^18) entries."""
        cfg = self.config
        typical = pop["mean_reach"] + 0.5 * max(cfg.margin, cfg.threshold)
        extent = np.maximum(pop["hi"] - pop["lo"], 0.0)
        cell = max((self.cells_factor if factor is None else factor) * typical, float(np.max(extent)) / 1.0e6, 1e-9)
        budget = min(max(int((self.cells_budget if budget is None else budget) * total), 1 << 18), (1 << 31) - 2)
        while True:
            dims = [int(d) for d in np.floor(extent / cell).astype(np.int64) + 1]
            if groups * math.prod(dims) <= budget:
                return cell, dims
            cell *= 1.05 * (groups * math.prod(dims) / budget) ** (1.0 / 3.0)

    def _cell_table(self, keys, first, total, n_keys, gather, gather_in, gather_rest):
        """The first-point table of sorted ``keys`` (fill kernel per CPU thread, or on CUDA an exclusive
        scan of per-key counts) and the ``gather`` launch of the sphere data in sorted order."""
        wp, kc = self.wp, self.kcells
        scan = self.cells_scan if self.cells_scan is not None else self.device.is_cuda

        def run(_k, lo, hi):
            wp.launch(gather, dim=hi - lo, inputs=gather_in + [lo] + gather_rest, device=self.device)
            if not scan:
                wp.launch(kc.cell_offsets, dim=hi - lo + (hi == total), inputs=[keys, lo, total, n_keys, first],
                          device=self.device)

        self._run_parts(run, self._parts(total))
        if scan:  # first = exclusive scan of the points per key (counts[n_keys] = 0: first[n_keys] = all valid)
            counts = self._buffer("cell_counts", n_keys + 1, wp.int32)
            counts[:n_keys + 1].zero_()
            wp.launch(kc.cell_counts, dim=total, inputs=[keys, n_keys, counts], device=self.device)
            wp.utils.array_scan(counts[:n_keys + 1], first[:n_keys + 1], inclusive=False)

    def _build_cloud_cells(self, rel_centre, rel_hull, bounding_radius, n, m, pop, absolute):
        """Moving-frame cell lists of the cloud members (``comoving.cloud_cell_keys``, no shells)."""
        wp, kc = self.wp, self.kc
        total = n * m
        cell, dims = self._cell_layout(pop, m, total, factor=self.cloud_cell_factor, budget=self.cloud_cells_budget)
        n_keys = m * math.prod(dims)
        keys = self._buffer("cloud_keys", 2 * total, wp.int32)
        perm = self._buffer("cloud_perm", 2 * total, wp.int32)
        origin = wp.vec3d(*pop["lo"])
        wp.launch(kc.cloud_cell_keys, dim=total, inputs=[rel_centre, rel_hull, n, origin, cell, *dims, n_keys, keys, perm],
                  device=self.device)
        wp.utils.radix_sort_pairs(keys, perm, total, end_bit=min(32, (n_keys + 1).bit_length() + 1))
        first = self._buffer("cloud_first", n_keys + 1, wp.int32)
        out = [self._buffer(f"cloud_s_{c}", total, t) for c, t in (("rel_centre", wp.vec3d), ("rel_hull", wp.float64),
                                                                    ("bounding_radius", wp.float64),
                                                                    ("centre", wp.vec3d), ("hull", wp.float64),
                                                                    ("radial", wp.vec2d))]
        self._cell_table(keys, first, total, n_keys, kc.cloud_cell_gather,
                         [perm, rel_centre, rel_hull, bounding_radius] + list(absolute), [n] + out)
        self.stats.update(cloud_cell=cell, cloud_dims=tuple(dims))
        return dict(arrays=[keys, perm, first] + out, n_keys=n_keys, origin=origin, cell=cell, dims=dims)

    def _build_cells(self, centre, hull, radial, bins, member, bounding_radius, n, m, pop):
        """Keys, radix sort, (group, cell) ranges and the gathered sphere data (``kernels/cells.py``)."""
        wp, kc = self.wp, self.kcells
        total = n * m
        groups = m * (bins.count + 1)
        cell, dims = self._cell_layout(pop, groups, total)
        n_keys = groups * math.prod(dims)
        keys = self._buffer("cell_keys", 2 * total, wp.int32)  # radix sort needs 2x room
        perm = self._buffer("cell_perm", 2 * total, wp.int32)
        origin = wp.vec3d(*pop["lo"])

        wide = self._wide
        count_wide = int(self._grid_inputs is not None)  # (else grid_inputs counted them)

        def run(_k, lo, hi):
            wp.launch(kc.cell_keys, dim=hi - lo, inputs=[centre, hull, radial, n, lo, bins, origin, cell, *dims, n_keys,
                                                         count_wide, keys, perm, wide], device=self.device)

        self._run_parts(run, self._interval_parts(m, n))
        wp.utils.radix_sort_pairs(keys, perm, total, end_bit=min(32, (n_keys + 1).bit_length() + 1))
        first = self._buffer("cell_first", n_keys + 1, wp.int32)
        out = [self._buffer(f"cell_s_{c}", total, t) for c, t in (("centre", wp.vec3d), ("hull", wp.float64),
                                                                   ("radial", wp.vec2d), ("member", wp.int32),
                                                                   ("bounding_radius", wp.float64))]

        self._cell_table(keys, first, total, n_keys, kc.cell_gather,
                         [perm, centre, hull, radial, member, bounding_radius], [n] + out)
        self.stats.update(cells_cell=cell, cells_dims=tuple(dims))
        return dict(arrays=[keys, perm, first] + out + [self._wide], n_keys=n_keys, origin=origin, cell=cell, dims=dims)

    def _query_partners(self, ctx, bounding_radius, queries, k, j0, tail):
        """Launch the partner query of ``Screener.partners`` on the last screen's cell lists (nothing
        O(N) to build per collision), or on its hash grid (built at first use) where it had none."""
        wp = self.wp
        centre, hull, radial, ids_d, skip = queries
        total = hull.shape[0]
        cells = ctx.get("cells")
        if cells is not None:
            keys, perm, first = cells["arrays"][:3]
            wp.launch(self.kcells.query_partner_cells, dim=total, inputs=[
                bounding_radius, keys, perm, first, ctx["centre"], ctx["hull"], ctx["radial"], self._wide, centre, hull,
                radial, ids_d, skip, ctx["n"], k, int(j0), ctx["bins"], cells["origin"], cells["cell"], *cells["dims"]]
                + tail, device=self.device)
        else:
            wp.launch(self.k.query_partners, dim=total, inputs=[
                self._hash_grid().id, bounding_radius, ctx["centre"], ctx["hull"], ctx["radial"], self._wide, centre,
                hull, radial, ids_d, skip, ctx["n"], k, int(j0), ctx["bins"], wp.vec3d(*ctx["origin"])] + tail,
                device=self.device)
