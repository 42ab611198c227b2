# Lorenz-63 closed-loop prediction: per trajectory the device relaxes, the readout learns
# the one-step map under teacher forcing, then its prediction is fed back as the next
# input. Prints the median valid prediction time (Lyapunov times) as a JSON line and
# writes the attractor PNG. Same figures as `swrc run lorenz` with the same settings.
#   swrc launch launch_configs/lorenz_closed_loop.yaml [seed:=2] [plot:=lorenz.png] ...
# record:=run.mcap logs every topic to MCAP; source:=false leaves the signal and target
# streams to `swrc replay`.
launch:
- arg: {name: namespace, default: /spinwave_lorenz}
- arg: {name: seed, default: "1"}
- arg: {name: backend, default: response, choice: [{value: response}, {value: llg}, {value: kernel}]}
- arg: {name: kernels, default: "", description: "kernel backend: kernel file (empty: the shipped calibration of the film)"}
- arg: {name: np, default: "8"}
- arg: {name: nv, default: "8"}
- arg: {name: theta, default: "2.0e-10"}
- arg: {name: trajectories, default: "5", description: "trajectories; the VPT is their median"}
- arg: {name: plot, default: lorenz_closed_loop.png, description: "attractor PNG (empty: none)"}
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
    - {name: task, value: lorenz}
    - {name: exit_when_done, value: true}
    - {name: plot, value: $(var plot)}
    - {name: seed, value: $(var seed)}
    - {name: np, value: $(var np)}
    - {name: nv, value: $(var nv)}
    - {name: theta, value: $(var theta)}
    - {name: lorenz_trajectories, value: $(var trajectories)}
- node:
    pkg: swrc
    exec: recorder
    name: recorder
    namespace: $(var namespace)
    if: $(var recording)
    param:
    - {name: output, value: $(var record)}
    - {name: overwrite, value: $(var overwrite)}
    - {name: task, value: lorenz}
    - {name: seed, value: $(var seed)}
    - {name: np, value: $(var np)}
    - {name: nv, value: $(var nv)}
    - {name: theta, value: $(var theta)}
    - {name: lorenz_trajectories, value: $(var trajectories)}
- node:
    pkg: swrc
    exec: signal_source
    name: source
    namespace: $(var namespace)
    if: $(var source)
    param:
    - {name: task, value: lorenz}
    - {name: wait_for_recorder, value: $(var recording)}
    - {name: seed, value: $(var seed)}
    - {name: lorenz_trajectories, value: $(var trajectories)}
