"""The optimization behind :func:`harness.inverse.fit.fit_by_rendering`: the Mitsuba scenes it renders, the
parameters as Dr.Jit variables (colours, ``log n``, unit normals), and the two optimizers (Adam on reverse-mode
gradients, Levenberg-Marquardt on forward-mode Jacobians)."""

from __future__ import annotations

import math

import numpy as np

from harness.mitsuba.render import interruptible

COLOR_PARAMETERS = ("ka", "kd", "ks")


class RenderedScenes:
    """The loaded Mitsuba scenes and their parameters, with the fitted names mapped onto scene keys."""

    def __init__(self, scenes, targets, objects, geometry: str):
        import mitsuba as mi

        from harness.mitsuba.scene import scene_dict
        from harness.plugins.loading import load_dict
        from harness.plugins.phong_integrator import channel_names

        def build(scene, aovs: bool):
            description = scene_dict(scene, geometry=geometry)
            description["integrator"]["aovs"] = aovs
            return load_dict(description)

        # The fit renders without AOVs (one BSDF call for both lobes: cheaper); the AOV scene is only
        # for reading the geometry once.
        self.loaded = [build(scene, aovs=False) for scene in scenes]
        self.scene_params = [mi.traverse(s) for s in self.loaded]
        self.with_aovs = build(scenes[0], aovs=True)
        self.prefixes = [f"object_{obj.index}" for obj in objects]
        self.targets = targets
        self.target_tensors = [mi.TensorXf(t.astype(np.float32)) for t in targets]
        names = channel_names("direct")
        self.normal_channels = [names.index(f"normal.{c}") for c in "XYZ"]

    def assign(self, k: int, values: dict, scene_parameters=None) -> None:
        """Set scene ``k``'s parameters (or ``scene_parameters``) to ``values`` (name -> Dr.Jit value)."""
        scene_parameters = self.scene_params[k] if scene_parameters is None else scene_parameters
        for name, value in values.items():
            for prefix in self.prefixes:
                scene_parameters[f"{prefix}.vertex_normals" if name == "normals" else f"{prefix}.bsdf.{name}"] = value
        scene_parameters.update()

    def render(self, k: int):
        import mitsuba as mi

        with interruptible():
            return mi.render(self.loaded[k], self.scene_params[k], spp=1)

    def final(self, values: dict) -> np.ndarray:
        """Renders (K, H, W, 3) with ``values`` (detached)."""
        import drjit as dr

        renders = []
        with dr.suspend_grad():
            for k in range(len(self.loaded)):
                self.assign(k, values)
                renders.append(np.asarray(self.render(k), dtype=np.float64)[..., :3])
        return np.stack(renders)

    def normal_map(self, values: dict) -> np.ndarray:
        """The shading-normal AOV (H, W, 3) of the first scene with ``values``."""
        import drjit as dr
        import mitsuba as mi

        with dr.suspend_grad(), interruptible():
            self.assign(0, values, mi.traverse(self.with_aovs))
            return np.asarray(mi.render(self.with_aovs, spp=1), dtype=np.float64)[..., self.normal_channels]


def scene_values(variables: dict) -> dict:
    """Scene parameter values from the optimized variables: ``n = exp(log n)``, unit normals."""
    import drjit as dr
    import mitsuba as mi

    out = {}
    for name, variable in variables.items():
        if name == "n":
            out["n"] = dr.exp(variable)
        elif name == "normals":
            out["normals"] = dr.ravel(dr.normalize(dr.unravel(mi.Vector3f, variable)))
        else:
            out[name] = variable
    return out


def to_variables(values: dict) -> dict:
    """The optimized Dr.Jit variables for plain ``values``: colours, ``log n``, flattened normals."""
    import mitsuba as mi

    out = {}
    for name, value in values.items():
        if name in COLOR_PARAMETERS:
            out[name] = mi.Color3f(value)
        elif name == "n":
            out["n"] = mi.Float(math.log(value))
        else:
            out["normals"] = mi.Float(np.asarray(value, dtype=np.float32).ravel())
    return out


def to_plain(variables: dict) -> dict:
    """Plain values from the optimized variables (inverse of :func:`to_variables`)."""
    out = {}
    for name, variable in variables.items():
        value = np.asarray(variable, dtype=np.float64)
        if name == "n":
            out["n"] = float(np.exp(value.ravel()[0]))
        elif name == "normals":
            vectors = value.reshape(-1, 3)
            out["normals"] = vectors / np.linalg.norm(vectors, axis=1, keepdims=True)
        else:
            out[name] = value.ravel().tolist()
    return out


def adam(scenes: RenderedScenes, start: dict, iterations: int, rates: dict, final_lr_fraction: float, record, progress):
    """Adam on the mean squared error; returns the final values and the observed-vertex mask."""
    import drjit as dr
    import mitsuba as mi

    optimizer = mi.ad.Adam(lr=1.0)
    for name, variable in to_variables(start).items():
        optimizer[name] = variable
    observed = None
    for iteration in range(iterations):
        fraction = final_lr_fraction ** (iteration / max(iterations - 1, 1))
        optimizer.set_learning_rate({name: rates[name] * fraction for name in start})
        total = 0.0
        for k in range(len(scenes.loaded)):
            # Each backward pass clears the graph's edges, so the scene values are derived afresh per render.
            scenes.assign(k, scene_values({name: optimizer[name] for name in start}))
            image = scenes.render(k)
            loss = dr.mean(dr.square(image[..., :3] - scenes.target_tensors[k]), axis=None) / len(scenes.loaded)
            with interruptible():  # renders again, backwards
                dr.backward(loss)
            total += float(loss.array[0])
        if "normals" in start and observed is None:
            gradient = np.asarray(dr.grad(optimizer["normals"])).reshape(-1, 3)
            observed = np.any(gradient != 0, axis=1)
        record(total, to_plain({name: optimizer[name] for name in start}), observed)
        optimizer.step()
        for name in start:
            if name in COLOR_PARAMETERS:
                # select, not dr.maximum: LLVM 23 can abort with "Cannot select: fmaximum" on it (as in
                # plugins.numerics), seen here after other kernels had run in the same process.
                value = dr.detach(optimizer[name])
                optimizer[name] = dr.select(value > 0, value, 0.0)
            elif name == "normals":
                optimizer["normals"] = scene_values({"normals": dr.detach(optimizer["normals"])})["normals"]
        if progress is not None:
            progress(iteration, total)
    return to_plain({name: dr.detach(optimizer[name]) for name in start}), observed


def _pack(values: dict) -> np.ndarray:
    return np.concatenate([np.log([values[n]]) if n == "n" else np.asarray(values[n], dtype=np.float64)
                           for n in values])


def _unpack(theta: np.ndarray, names: list[str]) -> dict:
    out, i = {}, 0
    for name in names:
        if name == "n":
            out["n"], i = float(np.exp(theta[i])), i + 1
        else:
            out[name], i = np.maximum(theta[i:i + 3], 0.0).tolist(), i + 3
    return out


def levenberg_marquardt(scenes: RenderedScenes, start: dict, iterations: int, record, progress):
    """Levenberg-Marquardt on the image residuals, Jacobian columns by forward-mode AD through ``mi.render``.

    One forward-mode render per parameter component and scene; Marquardt's diagonal scaling, so the step
    does not depend on the parameters' units. Colours are projected onto ``>= 0``. Stops early when the
    damping exceeds 1e10 (no step lowers the loss: converged to the float32 rendering precision).
    """
    import drjit as dr
    import mitsuba as mi

    names = list(start)
    targets = scenes.targets.reshape(len(scenes.loaded), -1)

    def residuals(values: dict) -> np.ndarray:
        images = scenes.final(scene_values(to_variables(values)))
        return (images.reshape(len(scenes.loaded), -1) - targets).ravel()

    def jacobian(values: dict) -> np.ndarray:
        columns = []
        for name in names:
            for component in range(1 if name == "n" else 3):
                column = []
                for k in range(len(scenes.loaded)):
                    trial = to_variables(values)
                    variable = trial[name]
                    dr.enable_grad(variable)
                    scenes.assign(k, scene_values(trial))
                    direction = mi.Float(1.0) if name == "n" else mi.Color3f([float(c == component) for c in range(3)])
                    dr.set_grad(variable, direction)
                    # mi.render differentiates inside an isolated scope: push the seed into the scene first.
                    dr.enqueue(dr.ADMode.Forward, variable)
                    dr.traverse(dr.ADMode.Forward, dr.ADFlag.ClearEdges)
                    image = scenes.render(k)
                    with interruptible():  # renders again, forwards
                        dr.forward_to(image)
                    column.append(np.asarray(dr.grad(image), dtype=np.float64)[..., :3].ravel())
                    dr.disable_grad(variable)
                columns.append(np.concatenate(column))
        return np.stack(columns, axis=1)

    values = dict(start)
    residual = residuals(values)
    loss = float(np.mean(residual**2))
    damping = 1e-3
    for iteration in range(iterations):
        record(loss, values, None)
        if loss == 0.0:  # the target is reproduced exactly: nothing left to improve
            break
        jac = jacobian(values)
        normal = jac.T @ jac
        gradient = jac.T @ residual
        theta = _pack(values)
        while damping <= 1e10:
            step = np.linalg.solve(normal + damping * np.diag(np.maximum(np.diag(normal), 1e-30)), -gradient)
            trial = _unpack(theta + step, names)
            trial_residual = residuals(trial)
            trial_loss = float(np.mean(trial_residual**2))
            if trial_loss < loss:
                values, residual, loss = trial, trial_residual, trial_loss
                damping = max(damping / 3, 1e-12)
                break
            damping *= 4
        if progress is not None:
            progress(iteration, loss)
        if damping > 1e10:
            break
    return values, _sensitivity(jacobian(values), names, len(residual))


def _sensitivity(jacobian: np.ndarray, names: list[str], count: int) -> dict[str, float]:
    """RMS image change per unit change of each parameter (``n``: per unit of ``log n``; colours: the
    largest channel). 0 means the images do not constrain the parameter (e.g. ``n`` when ``ks = 0``)."""
    rms = np.sqrt((jacobian**2).sum(axis=0) / count)
    out, i = {}, 0
    for name in names:
        width = 1 if name == "n" else 3
        out[name], i = float(rms[i:i + width].max()), i + width
    return out
