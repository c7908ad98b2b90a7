# Choose MuJoCo's EGL backend (on a headless machine) before any test module imports MuJoCo.
import lerobot_focal.envs.headless_gl  # noqa: F401
