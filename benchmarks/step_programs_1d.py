"""Fingerprints of the compiled 1D step programs, to show that a change leaves them as they were.

    PYTHONPATH=/path/to/old/checkout python benchmarks/step_programs_1d.py > old.txt
    python benchmarks/step_programs_1d.py > new.txt
    paste old.txt new.txt      # the same fingerprint: the same optimised XLA program

For the paper's PECM, RKPM and the accurate preset on Sod and Noh at two spacings, the step
(:func:`pecm_jax.integrate.step`) is compiled and its optimised HLO instructions hashed, with
the source-location metadata and the numbering of the reduction regions left out. Equal
fingerprints mean the same program: the same speed and, to the bit, the same results.
"""
import hashlib, re, jax
jax.config.update("jax_enable_x64", True)
from pecm_jax.scene import build, load_scene
from pecm_jax.integrate import init_carry, step
from pecm_jax.driver import initial_capacity
for name, method, preset in (("sod", "pecm", "paper"), ("sod", "rkpm", "paper"),
                             ("sod", "pecm", "accurate"), ("noh", "rkpm", "paper")):
    for dx in (1e-3, 1e-4):
        su = build(load_scene(name), method, dx=dx, preset=preset)
        m = initial_capacity(su.model, su.clouds)
        txt = jax.jit(lambda c: step(c, m, su.params)).lower(init_carry(su.clouds)).compile().as_text()
        ins = [re.sub(r"region_\d+\.\d+", "region", re.sub(r",? ?metadata=\{[^}]*\}", "", l)) for l in txt.splitlines() if " = " in l]
        print(name, method, preset, dx, su.clouds.x.shape[0], len(ins), hashlib.sha256("\n".join(ins).encode()).hexdigest()[:16], flush=True)
