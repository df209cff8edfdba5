"""SIMD-across-members propagation: the CasADi step function, vectorised over W members.

CasADi generates scalar C for one Runge-Kutta step (:func:`inference.dynamics.step.rk_step_function`).
The step is straight-line arithmetic plus ``sqrt``, ``sin``, ``cos`` and ``exp`` (the drag density), so the same text
runs W members at once when every local is a GCC vector of W doubles: this module rewrites
the generated step in that way (``double`` -> ``vector_size(8 W)``, inputs and outputs as
vectors, the elementary functions lane by lane) and adds a small C driver that loops over
the K steps of a group of W members and records the positions at the measurement nodes.
The arithmetic is the same as the scalar code's, operation for operation (results agree to
rounding, ~1e-12 relative); with W = 4 (AVX2) it is ~4x faster per member than the scalar
CasADi map on this machine's Xeon.

Groups of members are split over ``threads`` Python threads (ctypes releases the GIL).
The library is compiled once and cached like the CasADi ones (:mod:`inference.dynamics.codegen`).
Given the step's *maker* instead of the step (as :class:`inference.dynamics.propagator.ForwardModel`
does), :class:`SimdPropagator` first looks the library up by the inputs of its code
(:func:`simd_inputs`, :mod:`inference.dynamics.inputs_index`) and builds the step only when
that misses: a warm run loads the library without the ~1.6 s symbolic build of the degree-30 step.
"""

from __future__ import annotations

import ctypes
import os
import re
import tempfile
import threading
from pathlib import Path

import casadi as ca
import numpy as np

from inference.dynamics.codegen import DEFAULT_FLAGS, compile_source
from inference.dynamics.forces import CONSTANTS_SIZE
from inference.dynamics.inputs_index import input_key, library_for_inputs
from oed.results import plain

__all__ = ["simd_inputs", "simd_library", "simd_source", "SimdPropagator"]

_DRIVER = r"""
CASADI_SYMBOL_EXPORT int traj_simd(int K, int ngroups, const int* rec_slot,
    const double* x0, const double* drag, const double* thrust, const double* noise,
    const double* h, const double* t, const double* frame, int nframe, double* out, int nrec, int ncomp) {
  /* x0: groups x 6 x W; drag: groups x W; thrust, noise: groups x K x 3 x W (RSW);
     h, t: K; frame: nframe; out: groups x nrec x ncomp x W (ncomp = 3: positions, 6: states);
     rec_slot: K+1 (-1: not recorded) */
  vreal fr[NFRAME];
  if (nframe != NFRAME) return 1;
  if (ncomp != 3 && ncomp != 6) return 2;
  for (int i = 0; i < nframe; ++i) fr[i] = VB(frame[i]);
  for (int g = 0; g < ngroups; ++g) {
    vreal x[6], xn[6], hv, tv, thr[3], dr, nz[3];
    for (int i = 0; i < 6; ++i) x[i] = *(const vreal_u*)(x0 + ((size_t)g * 6 + i) * W);
    dr = *(const vreal_u*)(drag + (size_t)g * W);
    double* og = out + (size_t)g * nrec * ncomp * W;
    if (rec_slot[0] >= 0)
      for (int i = 0; i < ncomp; ++i) *(vreal_u*)(og + ((size_t)rec_slot[0] * ncomp + i) * W) = x[i];
    const vreal* arg[7] = {x, &hv, &tv, thr, &dr, nz, fr};
    vreal* res[1] = {xn};
    for (int k = 0; k < K; ++k) {
      hv = VB(h[k]);
      tv = VB(t[k]);
      for (int i = 0; i < 3; ++i) thr[i] = *(const vreal_u*)(thrust + (((size_t)g * K + k) * 3 + i) * W);
      for (int i = 0; i < 3; ++i) nz[i] = *(const vreal_u*)(noise + (((size_t)g * K + k) * 3 + i) * W);
      casadi_f0(arg, res, 0, 0, 0);
      for (int i = 0; i < 6; ++i) x[i] = xn[i];
      int s = rec_slot[k + 1];
      if (s >= 0)
        for (int i = 0; i < ncomp; ++i) *(vreal_u*)(og + ((size_t)s * ncomp + i) * W) = x[i];
    }
  }
  return 0;
}
"""

_ALLOWED_CALLS = {"vsq", "vsqrt", "vsin", "vcos", "vexp", "casadi_f0", "VB"}


def simd_source(step: ca.Function, width: int = 4) -> str:
    """C source of the W-wide vectorised ``step`` and its trajectory driver.

    Args:
        step: an SX step function with the ensemble signature of
            :func:`inference.dynamics.step.rk_step_function` (7 dense inputs, one 6-vector output).
        width: members per vector (4 = AVX2, 8 = AVX-512).

    Raises:
        ValueError: unsupported width, or generated code using functions other than
            ``sqrt``, ``sin``, ``cos``, ``exp`` and ``casadi_sq``.
    """
    if width not in (2, 4, 8):
        raise ValueError(f"width: expected 2, 4 or 8 members per vector, got {plain(width)}")
    hit = _SOURCES.get((id(step), width))
    if hit is not None and hit[0] is step:  # the same (lru-cached) step: its C is generated once a process
        return hit[1]
    source = _simd_source(step, width)
    _SOURCES[(id(step), width)] = (step, source)  # holding the step keeps its id unique
    return source


_SOURCES: dict = {}


def _simd_source(step: ca.Function, width: int) -> str:
    if step.n_in() != 7 or step.n_out() != 1 or step.size1_out(0) != 6:
        raise ValueError(f"step: expected the 7-input step signature of rk_step_function, got {step}")
    with tempfile.TemporaryDirectory() as d:
        cg = ca.CodeGenerator("gen.c", {"with_header": False})
        cg.add(step)
        cg.generate(d + os.sep)
        src = Path(d, "gen.c").read_text()
    a = src.index("static int casadi_f0(")
    b = src.index("\n}\n", a) + 3
    body = src[a:b]
    body = body.replace(
        "static int casadi_f0(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem) {",
        "static inline int casadi_f0(const vreal** arg, vreal** res, casadi_int* iw, vreal* w, int mem) {")
    body = body.replace("  casadi_real ", "  vreal ")
    body = re.sub(r"arg\[(\d+)\]\? arg\[\d+\]\[(\d+)\] : 0", r"arg[\1][\2]", body)
    body = re.sub(r"if \(res\[(\d+)\]!=0\) res\[\d+\]\[(\d+)\]=", r"res[\1][\2]=", body)
    body = re.sub(r"^(  a\d+=)([-+0-9.eE]+);$", r"\1VB(\2);", body, flags=re.M)
    body = (body.replace("casadi_sq(", "vsq(").replace("sqrt(", "vsqrt(")
            .replace("sin(", "vsin(").replace("cos(", "vcos(").replace("exp(", "vexp("))
    calls = set(re.findall(r"\b([A-Za-z_]\w*)\(", body)) - _ALLOWED_CALLS
    if calls or "casadi_real" in body or "?" in body or " w[" in body:
        raise ValueError(f"step: generated code not vectorisable (calls {sorted(calls)})")
    head = f"""#include <math.h>
#include <stddef.h>
#define CASADI_SYMBOL_EXPORT __attribute__((visibility("default")))
typedef long long int casadi_int;
#define W {width}
#define NFRAME {step.numel_in(6)}
typedef double vreal __attribute__((vector_size({8 * width})));
typedef double vreal_u __attribute__((vector_size({8 * width}), aligned(8)));
#define VB(c) ((vreal){{0}} + (c))
static inline vreal vsq(vreal x) {{ return x * x; }}
static inline vreal vsqrt(vreal x) {{ vreal y; for (int i = 0; i < W; ++i) y[i] = sqrt(x[i]); return y; }}
static inline vreal vsin(vreal x) {{ vreal y; for (int i = 0; i < W; ++i) y[i] = sin(x[i]); return y; }}
static inline vreal vcos(vreal x) {{ vreal y; for (int i = 0; i < W; ++i) y[i] = cos(x[i]); return y; }}
static inline vreal vexp(vreal x) {{ vreal y; for (int i = 0; i < W; ++i) y[i] = exp(x[i]); return y; }}
"""
    return head + body + _DRIVER


def simd_inputs(name: str, width: int = 4) -> str | None:
    """The inputs key (:func:`inference.dynamics.inputs_index.input_key`) of the SIMD library ``name``
    (``thrust_oed_simd<W>_<method>_<gravity mode>_<degree>``) of the ensemble step of
    :func:`inference.dynamics.step.rk_step_function` at ``width`` members per vector."""
    return input_key(name, DEFAULT_FLAGS, extra=(f"simd width {width}", "rk_step_function ensemble step"))


def simd_library(name: str, make_step, width: int = 4, verbose: bool = False) -> tuple[Path, bool]:
    """The SIMD library of the step ``make_step()`` builds: the cached one recorded for its inputs
    (:func:`simd_inputs`; ``make_step`` is not called), else :func:`compile_source` of
    :func:`simd_source` (a cache hit on the source, a wait for this process's build, or a build),
    which records the inputs.

    Returns:
        ``(so_path, compiled_now)``.
    """
    inputs = simd_inputs(name, width)
    so_path = library_for_inputs(name, inputs)
    if so_path is not None:
        return so_path, False
    return compile_source(name, simd_source(make_step(), width), verbose=verbose, inputs=inputs)


_P = ctypes.POINTER(ctypes.c_double)
_IP = ctypes.POINTER(ctypes.c_int)


def _ptr(arr: np.ndarray, offset_bytes: int = 0):
    return ctypes.cast(ctypes.c_void_p(int(arr.ctypes.data) + int(offset_bytes)), _P)


class SimdPropagator:
    """Positions at the recorded grid nodes for many members, W at a time.

    Args:
        step: the ensemble step (:func:`inference.dynamics.step.rk_step_function`), or a
            callable without arguments that returns it: then the library is first looked up by
            its inputs (:func:`simd_library`) and the step built only when that misses (the
            callable must build the step of :func:`rk_step_function` that ``name`` names).
        name: library base name (C identifier).
        grid: :class:`inference.dynamics.grid.IntegrationGrid`.
        frame: :attr:`oed.frames.EarthRotation.frame_vector`.
        thrust_direction_rsw: ``(n_seg, 3)`` planned unit thrust direction of each segment
            (``maneuver.thrust_direction_rsw``).
        width: members per SIMD vector.
        threads: Python threads over member groups.
        verbose: print when compiling.
    """

    def __init__(self, step, name: str, grid, frame, thrust_direction_rsw, width: int = 4, threads: int = 2,
                 verbose: bool = False):
        self.width = width
        self.threads = threads
        if isinstance(step, ca.Function):
            self.library_path, self.compiled_now = compile_source(name, simd_source(step, width), verbose=verbose)
            n_frame = step.numel_in(6)
        else:
            self.library_path, self.compiled_now = simd_library(name, step, width, verbose)
            n_frame = CONSTANTS_SIZE  # the step's frame input (rk_step_function)
        lib = ctypes.CDLL(str(self.library_path))
        self._f = lib.traj_simd
        self._f.argtypes = [ctypes.c_int, ctypes.c_int, _IP, _P, _P, _P, _P, _P, _P, _P, ctypes.c_int, _P,
                            ctypes.c_int, ctypes.c_int]
        self._f.restype = ctypes.c_int
        self._lib = lib
        self.K = grid.n_steps
        nodes = np.asarray(grid.measurement_index)  # increasing: the times are
        self._nrec = nodes.size
        self._rec = -np.ones(self.K + 1, dtype=np.int32)
        self._rec[nodes] = np.arange(nodes.size, dtype=np.int32)
        self._rec_all = np.arange(self.K + 1, dtype=np.int32)
        self._h = np.ascontiguousarray(grid.step_s, dtype=float)
        self._t = np.ascontiguousarray(grid.nodes_s[:-1], dtype=float)
        self._on = np.asarray(grid.thrust_on, dtype=float)
        self._direction = np.asarray(thrust_direction_rsw, dtype=float).reshape(self._on.shape[1], 3)
        self._frame = np.ascontiguousarray(frame, dtype=float)
        if self._frame.size != n_frame:
            raise ValueError(f"frame: expected the step's {n_frame} constants, got {self._frame.size}")

    def propagate(self, psi: np.ndarray, noise: np.ndarray | None) -> np.ndarray:
        """``(N, m, 3)`` positions; ``psi`` (N, 7 + n_seg), ``noise`` (N, K, 3) or None."""
        return self._run(psi, noise, self._rec, self._nrec, 3)

    def states(self, psi: np.ndarray, noise: np.ndarray | None) -> np.ndarray:
        """``(N, K + 1, 6)`` inertial states at every grid node (the same library and
        arithmetic as :meth:`propagate`: no second compile for a trajectory)."""
        return self._run(psi, noise, self._rec_all, self.K + 1, 6)

    def _run(self, psi, noise, rec, nrec: int, ncomp: int) -> np.ndarray:
        W, K = self.width, self.K
        n = psi.shape[0]
        G = -(-n // W)
        pad = G * W - n
        ps = np.concatenate([psi, np.repeat(psi[-1:], pad, axis=0)]) if pad else psi
        x0 = np.ascontiguousarray(ps[:, :6].reshape(G, W, 6).transpose(0, 2, 1))
        drag = np.ascontiguousarray(ps[:, 6].reshape(G, W))
        # RSW thrust of each member and step, sum_k on_k a_k u_k (um/s^2)
        thrust = np.einsum("ks,ns,sj->nkj", self._on, ps[:, 7:], self._direction)
        thrust = np.ascontiguousarray(thrust.reshape(G, W, K, 3).transpose(0, 2, 3, 1))
        if noise is None:
            nz = np.zeros((G, K, 3, W))
        else:
            nzp = np.concatenate([noise, np.repeat(noise[-1:], pad, axis=0)]) if pad else noise
            nz = np.ascontiguousarray(nzp.reshape(G, W, K, 3).transpose(0, 2, 3, 1))
        out = np.empty((G, nrec, ncomp, W))
        errors = []

        def work(a: int, b: int) -> None:
            if b <= a:
                return
            rc = self._f(K, b - a, rec.ctypes.data_as(_IP), _ptr(x0, a * 6 * W * 8), _ptr(drag, a * W * 8),
                         _ptr(thrust, a * K * 3 * W * 8), _ptr(nz, a * K * 3 * W * 8), _ptr(self._h), _ptr(self._t),
                         _ptr(self._frame), int(self._frame.size), _ptr(out, a * nrec * ncomp * W * 8),
                         int(nrec), int(ncomp))
            if rc:
                errors.append(rc)

        bounds = np.linspace(0, G, min(self.threads, G) + 1).astype(int)
        if len(bounds) == 2:
            work(0, G)
        else:
            pool = [threading.Thread(target=work, args=(int(bounds[i]), int(bounds[i + 1])))
                    for i in range(len(bounds) - 1)]
            for th in pool:
                th.start()
            for th in pool:
                th.join()
        if errors:
            raise RuntimeError(f"traj_simd failed with code {errors[0]}")
        return out.transpose(0, 3, 1, 2).reshape(G * W, nrec, ncomp)[:n]
