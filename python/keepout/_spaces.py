"""Discrete and Box spaces: gymnasium's when it can be imported, else small
stand-ins with the same interface (sample, seed, contains, n / shape / dtype,
low / high), so that keepout works without packages Debian lacks."""

import numpy as np

try:  # pragma: no cover - depends on what is installed
    from gymnasium.spaces import Box, Discrete, MultiDiscrete  # noqa: F401

    GYMNASIUM = True
except ImportError:
    GYMNASIUM = False

try:  # pragma: no cover - gymnasium 1.0 and later
    from gymnasium.vector import AutoresetMode  # noqa: F401
except ImportError:
    import enum

    class AutoresetMode(enum.Enum):
        """gymnasium.vector.AutoresetMode's stand-in (its names and values)"""

        NEXT_STEP = "NextStep"
        SAME_STEP = "SameStep"
        DISABLED = "Disabled"

    class Space:
        def __init__(self, shape, dtype, seed=None):
            self.shape = shape
            self.dtype = np.dtype(dtype)
            self._np_random = np.random.default_rng(seed)

        def seed(self, seed=None):
            self._np_random = np.random.default_rng(seed)
            return [seed]

        @property
        def np_random(self):
            return self._np_random

        def __contains__(self, x):
            return self.contains(x)

    class Discrete(Space):
        """{start, ..., start + n - 1}"""

        def __init__(self, n, seed=None, start=0):
            if int(n) < 1:
                raise ValueError(f"Discrete: n = {n}; expected at least 1")
            super().__init__((), np.int64, seed)
            self.n = np.int64(n)
            self.start = np.int64(start)

        def sample(self, mask=None):
            if mask is not None:
                allowed = np.flatnonzero(np.asarray(mask, dtype=np.int8))
                if allowed.size == 0:
                    return self.start
                return self.start + np.int64(self._np_random.choice(allowed))
            return self.start + np.int64(self._np_random.integers(self.n))

        def contains(self, x):
            if isinstance(x, (int, np.integer)):
                v = int(x)
            elif isinstance(x, np.ndarray) and x.shape == () and np.issubdtype(x.dtype, np.integer):
                v = int(x)
            else:
                return False
            return int(self.start) <= v < int(self.start + self.n)

        def __repr__(self):
            return f"Discrete({self.n})" if self.start == 0 else f"Discrete({self.n}, start={self.start})"

        def __eq__(self, other):
            return isinstance(other, Discrete) and self.n == other.n and self.start == other.start

    class Box(Space):
        """the product of intervals [low, high] (either may be infinite)"""

        def __init__(self, low, high, shape=None, dtype=np.float32, seed=None):
            if shape is None:
                shape = np.broadcast(np.asarray(low), np.asarray(high)).shape
            shape = tuple(int(s) for s in shape)
            super().__init__(shape, dtype, seed)
            self.low = np.broadcast_to(np.asarray(low, dtype=self.dtype), shape).copy()
            self.high = np.broadcast_to(np.asarray(high, dtype=self.dtype), shape).copy()
            if np.any(self.low > self.high):
                raise ValueError("Box: low above high")

        def sample(self, mask=None):
            lo, hi = self.low.astype(np.float64), self.high.astype(np.float64)
            out = np.empty(self.shape)
            both = np.isfinite(lo) & np.isfinite(hi)
            out[both] = self._np_random.uniform(lo[both], hi[both])
            below = np.isfinite(hi) & ~np.isfinite(lo)
            above = np.isfinite(lo) & ~np.isfinite(hi)
            free = ~np.isfinite(lo) & ~np.isfinite(hi)
            out[below] = hi[below] - self._np_random.exponential(size=below.sum())
            out[above] = lo[above] + self._np_random.exponential(size=above.sum())
            out[free] = self._np_random.normal(size=free.sum())
            return out.astype(self.dtype)

        def contains(self, x):
            x = np.asarray(x)
            if x.shape != self.shape or not np.can_cast(x.dtype, self.dtype, casting="same_kind"):
                return False
            return bool(np.all(x >= self.low) and np.all(x <= self.high))

        def __repr__(self):
            return f"Box({self.low.min()}, {self.high.max()}, {self.shape}, {self.dtype})"

        def __eq__(self, other):
            return (isinstance(other, Box) and self.shape == other.shape and self.dtype == other.dtype
                    and np.array_equal(self.low, other.low) and np.array_equal(self.high, other.high))

    class MultiDiscrete(Space):
        """the product of {0, ..., nvec[i] - 1}: one Discrete a place (a vector env's actions)"""

        def __init__(self, nvec, dtype=np.int64, seed=None):
            self.nvec = np.asarray(nvec, dtype=np.int64)
            if self.nvec.ndim == 0 or np.any(self.nvec < 1):
                raise ValueError("MultiDiscrete: expected a list of counts, each at least 1")
            super().__init__(self.nvec.shape, dtype, seed)

        def sample(self, mask=None):
            return (self._np_random.random(self.nvec.shape) * self.nvec).astype(self.dtype)

        def contains(self, x):
            x = np.asarray(x)
            if x.shape != self.shape or x.dtype.kind not in "iu":
                return False
            return bool(np.all(x >= 0) and np.all(x < self.nvec))

        def __repr__(self):
            return f"MultiDiscrete({self.nvec})"

        def __eq__(self, other):
            return isinstance(other, MultiDiscrete) and np.array_equal(self.nvec, other.nvec)
