# NARMA10 on the emulated spin-wave reservoir: signal source -> readout -> device -> readout.
# The readout trains on burn_in..burn_in+train, predicts the test block, prints the test
# NRMSE as a JSON line and ends the launch. Same figures as `swrc run narma10` with the
# same settings.
#   swrc launch launch_configs/narma10.yaml [seed:=2] [solver:=rls] [backend:=llg|kernel] ...
# record:=run.mcap logs every topic to MCAP (the source waits for the recorder and stays
# within its credit, so the file holds every step); source:=false leaves the signal and
# target streams to `swrc replay`.
launch:
- arg: {name: namespace, default: /spinwave, description: "namespace of the three nodes"}
- arg: {name: seed, default: "1", description: "seed of the masks and the input series"}
- arg: {name: backend, default: response, description: "device model", choice: [{value: response}, {value: llg}, {value: kernel}]}
- arg: {name: kernels, default: "", description: "kernel backend: kernel file (empty: the shipped calibration of the film)"}
- arg: {name: np, default: "8", description: "contacts"}
- arg: {name: nv, default: "8", description: "virtual nodes per step"}
- arg: {name: theta, default: "2.0e-10", description: "slot duration, s"}
- arg: {name: burn_in, default: "1000"}
- arg: {name: train, default: "5000"}
- arg: {name: test, default: "5000"}
- arg: {name: solver, default: lstsq, description: "readout training", choice: [{value: lstsq}, {value: rls}]}
- arg: {name: rls_delta, default: "1.0e-20", description: "rls: prior on standardised features (below the rank cutoff)"}
- arg: {name: rate, default: "0.0", description: "source rate in Hz (0: as fast as the graph takes it)"}
- arg: {name: record, default: "", description: "MCAP file to record every topic to (empty: no recording)"}
- arg: {name: source, default: "true", description: "run the signal source (false: replay signal and target into the graph)"}
- arg: {name: overwrite, default: "false", description: "replace an existing record:= file (otherwise it is refused)"}
- arg: {name: step_deadline, default: "0.0", description: "s a step may wait for the device (0: from the backend)"}
- arg: {name: on_gap, default: fail, description: "a lost step fails the run, or is skipped and the result marked partial", choice: [{value: fail}, {value: skip}]}
- let: {name: recording, value: "$(not-equals '$(var record)' '')"}
- node:
    pkg: swrc
    exec: spinwave_device
    name: device
    namespace: $(var namespace)
    param:
    - {name: backend, value: $(var backend)}
    - {name: kernels, value: "'$(var kernels)'"}
    - {name: seed, value: $(var seed)}
    - {name: np, value: $(var np)}
    - {name: nv, value: $(var nv)}
    - {name: theta, value: $(var theta)}
- node:
    pkg: swrc
    exec: reservoir_readout
    name: readout
    namespace: $(var namespace)
    on_exit: shutdown
    param:
    - {name: step_deadline, value: $(var step_deadline)}
    - {name: on_gap, value: $(var on_gap)}
    - {name: task, value: narma10}
    - {name: solver, value: $(var solver)}
    - {name: rls_delta, value: $(var rls_delta)}
    - {name: exit_when_done, value: true}
    - {name: seed, value: $(var seed)}
    - {name: np, value: $(var np)}
    - {name: nv, value: $(var nv)}
    - {name: theta, value: $(var theta)}
    - {name: burn_in, value: $(var burn_in)}
    - {name: train, value: $(var train)}
    - {name: test, value: $(var test)}
- node:
    pkg: swrc
    exec: recorder
    name: recorder
    namespace: $(var namespace)
    if: $(var recording)
    param:
    - {name: output, value: $(var record)}
    - {name: overwrite, value: $(var overwrite)}
    - {name: task, value: narma10}
    - {name: solver, value: $(var solver)}
    - {name: rls_delta, value: $(var rls_delta)}
    - {name: seed, value: $(var seed)}
    - {name: np, value: $(var np)}
    - {name: nv, value: $(var nv)}
    - {name: theta, value: $(var theta)}
    - {name: burn_in, value: $(var burn_in)}
    - {name: train, value: $(var train)}
    - {name: test, value: $(var test)}
- node:
    pkg: swrc
    exec: signal_source
    name: source
    namespace: $(var namespace)
    if: $(var source)
    param:
    - {name: task, value: narma10}
    - {name: wait_for_recorder, value: $(var recording)}
    - {name: rate, value: $(var rate)}
    - {name: seed, value: $(var seed)}
    - {name: burn_in, value: $(var burn_in)}
    - {name: train, value: $(var train)}
    - {name: test, value: $(var test)}
