"""``python -m services.sim --world twil_wam --mode lockstep [--gui] [--config FILE] [bus options]``."""

from services.sim.service import cli_app

if __name__ == "__main__":
    cli_app(prog_name="python -m services.sim")
