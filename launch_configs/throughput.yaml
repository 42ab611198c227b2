# Throughput and latency of the graph: the source streams the uniform input (as fast as
# the graph takes it, or at `rate` Hz), the readout encodes it, the device answers and the
# readout predicts every step; the run ends after `steps` readouts with a JSON line of
# steps/s, step latency (current published -> readout received) p50 / p99 / p99.9 and its
# histogram, gaps and rejections. `swrc bench pipeline` runs this file.
# record:=run.mcap also logs every topic to MCAP (the source waits for the recorder and
# stays within its credit, so the file holds every step); `swrc bench record` compares
# the graph's throughput with and without it.
launch:
- arg: {name: namespace, default: /spinwave_bench}
- arg: {name: steps, default: "100000"}
- arg: {name: rate, default: "0.0", description: "source rate in Hz (0: as fast as the graph takes it)"}
- arg: {name: backend, default: response, choice: [{value: response}, {value: llg}, {value: kernel}]}
- arg: {name: kernels, default: "", description: "kernel backend: kernel file (empty: the shipped calibration of the film)"}
- arg: {name: np, default: "8"}
- arg: {name: nv, default: "8"}
- arg: {name: theta, default: "2.0e-10"}
- arg: {name: status_period, default: "0.5"}
- arg: {name: record, default: "", description: "MCAP file to record every topic to (empty: no recording)"}
- arg: {name: compression, default: zstd, description: "recording chunk compression", choice: [{value: zstd}, {value: lz4}, {value: none}]}
- arg: {name: chunk_size, default: "1048576", description: "recording: uncompressed bytes per chunk"}
- arg: {name: overwrite, default: "false", description: "replace an existing record:= file (otherwise it is refused)"}
- arg: {name: step_deadline, default: "0.0", description: "s a step may wait for the device (0: from the backend)"}
- arg: {name: on_gap, default: fail, description: "a lost step fails the run, or is skipped and the result marked partial", choice: [{value: fail}, {value: skip}]}
- arg: {name: realtime_priority, default: "0", description: "SCHED_FIFO priority of the device, the readout and the source (0: the default scheduler; needs CAP_SYS_NICE)"}
- let: {name: recording, value: "$(not-equals '$(var record)' '')"}
- node:
    pkg: swrc
    exec: spinwave_device
    name: device
    namespace: $(var namespace)
    param:
    - {name: backend, value: $(var backend)}
    - {name: kernels, value: "'$(var kernels)'"}
    - {name: np, value: $(var np)}
    - {name: nv, value: $(var nv)}
    - {name: theta, value: $(var theta)}
    - {name: status_period, value: $(var status_period)}
    - {name: realtime_priority, value: $(var realtime_priority)}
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
    - {name: mode, value: predict}
    - {name: solver, value: rls}
    - {name: stop_after, value: $(var steps)}
    - {name: exit_when_done, value: true}
    - {name: np, value: $(var np)}
    - {name: nv, value: $(var nv)}
    - {name: theta, value: $(var theta)}
    - {name: realtime_priority, value: $(var realtime_priority)}
- node:
    pkg: swrc
    exec: recorder
    name: recorder
    namespace: $(var namespace)
    if: $(var recording)
    param:
    - {name: output, value: $(var record)}
    - {name: overwrite, value: $(var overwrite)}
    - {name: compression, value: $(var compression)}
    - {name: chunk_size, value: $(var chunk_size)}
- node:
    pkg: swrc
    exec: signal_source
    name: source
    namespace: $(var namespace)
    param:
    - {name: task, value: uniform}
    - {name: wait_for_recorder, value: $(var recording)}
    - {name: steps, value: $(var steps)}
    - {name: rate, value: $(var rate)}
    - {name: realtime_priority, value: $(var realtime_priority)}
