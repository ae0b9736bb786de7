"""The tests' smallest lifting configuration, as TOML text: one template for every test that needs one."""

from __future__ import annotations


def lifting_toml(
    *,
    name: str = "tiny",
    precision: str = "float64",
    seed: int | None = None,
    parameters: tuple[str, ...] = ("upper_arm", "thigh"),
    default_bounds: tuple[float, float] | None = None,
    n: int = 4,
    heights: tuple[float, ...] = (1.0,),
    outer_iterations: int = 4,
    inner_iterations: int = 5,
    restarts: int = 1,
    tol: str | None = "1e-4",
    broyden: bool = False,
    noise_seeds: int | None = None,
) -> str:
    """A lifting sweep of ``n`` uniform candidates over ``parameters``, one generated human (subject 04's
    size), the 5 kg box at ``heights``, short posture solves (``tol`` as written in TOML, None: the default;
    ``broyden``: quasi-Newton inner steps; ``noise_seeds``: ``task.noise_seeds``, None: the default, 0: a sweep
    measures no noise floor, which saves compiling and running the salted evaluation). ``{out}`` is left in for the output folder
    (``text.format(out=...)``); so are any ``{...}`` given as values (``name="{name}"``)."""
    run = [f'name = "{name}"', 'output = "{out}"', f'precision = "{precision}"']
    if seed is not None:
        run.append(f"seed = {seed}")
    design = ["parameters = [" + ", ".join(f'"{p}"' for p in parameters) + "]"]
    if default_bounds is not None:
        design.append(f"default_bounds = [{default_bounds[0]}, {default_bounds[1]}]")
    lines = [
        "",
        "[run]",
        *run,
        "[design]",
        *design,
        "[sampler]",
        'kind = "uniform"',
        f"n = {n}",
        "[humans]",
        "generated = [4]",
        "[task]",
        'kind = "lifting"',
        "heights = [" + ", ".join(f"{h}" for h in heights) + "]",
        *([f"noise_seeds = {noise_seeds}"] if noise_seeds is not None else []),
        "[solver]",
        f"outer_iterations = {outer_iterations}",
        f"inner_iterations = {inner_iterations}",
        f"restarts = {restarts}",
        *([f"tol = {tol}"] if tol is not None else []),
        *(["broyden = true"] if broyden else []),
        "",
    ]
    return "\n".join(lines)
