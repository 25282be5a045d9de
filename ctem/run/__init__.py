"""One run of the engine, in one room per concern.

* :mod:`ctem.run.impacts`: the impacts (sampler, explicit craters, form and ejecta vectors);
* :mod:`ctem.run.state`: the run state and its checkpoints, the truth table;
* :mod:`ctem.run.loop`: the loop itself (:func:`simulate`);
* :mod:`ctem.run.outputs`: the run directory (lock, completion marker, files, provenance);
* :mod:`ctem.run.result`: :class:`RunResult`, :func:`run_config` and :func:`open_run`.
"""

from ctem.degradation import diffuse_periodic
from ctem.run.impacts import (EjectaModel, Sampler, cavity_volume_m3, drawn_diameters, explicit_impacts,
                              form_records, num_random_impacts, resolvable, resolve_target)
from ctem.run.loop import LoopResult, loop_options, simulate
from ctem.run.outputs import (LOCK_NAME, RUN_JSON, RunDirectory, resolved_config, smallest_counted_m,
                              surface_id_for, surface_meta, write_run_directory)
from ctem.run.result import RunResult, open_run, run_config
from ctem.run.state import CHECKPOINT_NAME, FORMED_COLUMNS, RunState, truth_table

__all__ = ["simulate", "run_config", "open_run", "RunResult", "LoopResult", "RunDirectory", "RunState",
           "truth_table", "write_run_directory", "form_records", "resolvable", "drawn_diameters",
           "num_random_impacts", "explicit_impacts", "resolve_target", "cavity_volume_m3", "Sampler",
           "EjectaModel", "loop_options", "diffuse_periodic", "surface_id_for", "surface_meta",
           "resolved_config", "smallest_counted_m", "CHECKPOINT_NAME", "FORMED_COLUMNS", "LOCK_NAME",
           "RUN_JSON"]
