# promtool test rules omnilux.rules.test.yml: each of the eight alerts fires on the series that should
# raise it, and stays quiet on a healthy rig.
rule_files:
  - omnilux.rules.yml
evaluation_interval: 1m
tests:
  - interval: 1m
    input_series:
      - series: 'omnilux_camera_stale{job="omnilux",instance="rig-a:8480",camera="viewport"}'
        values: '0 0 1 1 1 1'
      - series: 'omnilux_camera_stale{job="omnilux",instance="rig-b:8480",camera="viewport"}'
        values: '0 0 0 0 0 0'
    alert_rule_test:
      - eval_time: 5m
        alertname: OmniluxCameraStale
        exp_alerts:
          - exp_labels:
              severity: critical
              job: omnilux
              instance: rig-a:8480
              camera: viewport
            exp_annotations:
              summary: "rig-a:8480: camera viewport has sent no recent frame"

  - interval: 1m
    input_series:
      - series: 'omnilux_map_age_seconds{job="omnilux",instance="rig-a:8480"}'
        values: '21600+60x10'
      - series: 'omnilux_map_age_seconds{job="omnilux",instance="rig-b:8480"}'
        values: '60+60x10'
    alert_rule_test:
      - eval_time: 10m
        alertname: OmniluxMapOld
        exp_alerts:
          - exp_labels:
              severity: warning
              job: omnilux
              instance: rig-a:8480
            exp_annotations:
              summary: "rig-a:8480: the map in use is 6h 10m 0s old"

  - interval: 1m
    input_series:
      - series: 'omnilux_map_builds_total{job="omnilux",instance="rig-a:8480",result="failed"}'
        values: '0+1x60'
      - series: 'omnilux_map_builds_total{job="omnilux",instance="rig-a:8480",result="ok"}'
        values: '3x60'
      - series: 'omnilux_map_builds_total{job="omnilux",instance="rig-b:8480",result="failed"}'
        values: '0+1x60'
      - series: 'omnilux_map_builds_total{job="omnilux",instance="rig-b:8480",result="ok"}'
        values: '0+1x60'
    alert_rule_test:
      - eval_time: 60m
        alertname: OmniluxRebuildFailing
        exp_alerts:
          - exp_labels:
              severity: warning
              job: omnilux
              instance: rig-a:8480
              result: failed
            exp_annotations:
              summary: "rig-a:8480: every map build of the last half hour failed"

  - interval: 1m
    input_series:
      - series: 'omnilux_camera_dropped_frames_total{job="omnilux",instance="rig-a:8480",camera="viewport"}'
        values: '0+30x30'
      - series: 'omnilux_compositor_dropped_frames_total{job="omnilux",instance="rig-a:8480"}'
        values: '0x30'
      - series: 'omnilux_camera_dropped_frames_total{job="omnilux",instance="rig-b:8480",camera="viewport"}'
        values: '0x30'
      - series: 'omnilux_compositor_dropped_frames_total{job="omnilux",instance="rig-b:8480"}'
        values: '0x30'
    alert_rule_test:
      - eval_time: 30m
        alertname: OmniluxFramesDropping
        exp_alerts:
          - exp_labels:
              severity: warning
              instance: rig-a:8480
            exp_annotations:
              summary: "rig-a:8480: 0.50 frames a second dropped"

  - interval: 1m
    input_series:
      - series: 'up{job="omnilux",instance="rig-a:8480"}'
        values: '1 1 0 0 0 0'
      - series: 'up{job="omnilux",instance="rig-b:8480"}'
        values: '1 1 1 1 1 1'
      - series: 'omnilux_camera_connected{job="omnilux",instance="rig-a:8480",camera="fisheye"}'
        values: '1 0 0 0 0 0'
      - series: 'omnilux_camera_connected{job="omnilux",instance="rig-b:8480",camera="fisheye"}'
        values: '1 1 1 1 1 1'
    alert_rule_test:
      - eval_time: 5m
        alertname: OmniluxDown
        exp_alerts:
          - exp_labels:
              severity: critical
              job: omnilux
              instance: rig-a:8480
            exp_annotations:
              summary: "omnilux on rig-a:8480 does not answer /metrics"
      - eval_time: 5m
        alertname: OmniluxCameraDisconnected
        exp_alerts:
          - exp_labels:
              severity: warning
              job: omnilux
              instance: rig-a:8480
              camera: fisheye
            exp_annotations:
              summary: "rig-a:8480: camera fisheye is not open"

  - interval: 1m
    input_series:
      # rig-a has had no map for twelve minutes; rig-b just started.
      - series: 'omnilux_map_age_seconds{job="omnilux",instance="rig-a:8480"}'
        values: '-1x12'
      - series: 'omnilux_uptime_seconds{job="omnilux",instance="rig-a:8480"}'
        values: '0+60x12'
      - series: 'omnilux_map_age_seconds{job="omnilux",instance="rig-b:8480"}'
        values: '-1x12'
      - series: 'omnilux_uptime_seconds{job="omnilux",instance="rig-b:8480"}'
        values: '0+1x12'
      # rig-a's p99 is 150 ms for a quarter of an hour, rig-b's 20 ms.
      - series: 'omnilux_frame_latency_p99_seconds{job="omnilux",instance="rig-a:8480"}'
        values: '0.15x15'
      - series: 'omnilux_frame_latency_p99_seconds{job="omnilux",instance="rig-b:8480"}'
        values: '0.02x15'
    alert_rule_test:
      - eval_time: 12m
        alertname: OmniluxNoMap
        exp_alerts:
          - exp_labels:
              severity: warning
              job: omnilux
              instance: rig-a:8480
            exp_annotations:
              summary: "rig-a:8480: no radiance map ten minutes after start"
      - eval_time: 15m
        alertname: OmniluxLatencyHigh
        exp_alerts:
          - exp_labels:
              severity: warning
              job: omnilux
              instance: rig-a:8480
            exp_annotations:
              summary: "rig-a:8480: live composite p99 latency 150ms"
