# Alerting rules over the metrics an omnilux daemon serves at GET /metrics. Every rig is
# one scrape target; `instance` tells the rigs apart (prometheus.example.yml). The
# thresholds are a lab's starting point: a map older than its rebuild interval by far,
# a camera silent for a minute, builds failing for a quarter of an hour.
groups:
  - name: omnilux
    rules:
      - alert: OmniluxDown
        expr: up{job="omnilux"} == 0
        for: 2m
        labels:
          severity: critical
        annotations:
          summary: "omnilux on {{ $labels.instance }} does not answer /metrics"

      - alert: OmniluxCameraStale
        expr: omnilux_camera_stale == 1
        for: 1m
        labels:
          severity: critical
        annotations:
          summary: "{{ $labels.instance }}: camera {{ $labels.camera }} has sent no recent frame"

      - alert: OmniluxCameraDisconnected
        expr: omnilux_camera_connected == 0
        for: 2m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }}: camera {{ $labels.camera }} is not open"

      - alert: OmniluxNoMap
        expr: omnilux_map_age_seconds < 0 and omnilux_uptime_seconds > 600
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }}: no radiance map ten minutes after start"

      - alert: OmniluxMapOld
        # Six hours: a lab whose light changes rebuilds far more often (rebuild_interval_s,
        # the light meter); a map this old means the builds stopped.
        expr: omnilux_map_age_seconds > 6 * 3600
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }}: the map in use is {{ $value | humanizeDuration }} old"

      - alert: OmniluxRebuildFailing
        # Builds ended failed and none succeeded in the last half hour.
        expr: >
          increase(omnilux_map_builds_total{result="failed"}[30m]) > 0
          and on(instance) increase(omnilux_map_builds_total{result="ok"}[30m]) == 0
        for: 15m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }}: every map build of the last half hour failed"

      - alert: OmniluxFramesDropping
        # Drops of the drivers' queues or of the compositor, rising for ten minutes.
        expr: >
          sum by (instance) (rate(omnilux_camera_dropped_frames_total[5m]))
          + sum by (instance) (rate(omnilux_compositor_dropped_frames_total[5m])) > 0.1
        for: 10m
        labels:
          severity: warning
        annotations:
          summary: '{{ $labels.instance }}: {{ printf "%.2f" $value }} frames a second dropped'

      - alert: OmniluxLatencyHigh
        expr: omnilux_frame_latency_p99_seconds > 0.1
        for: 10m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }}: live composite p99 latency {{ $value | humanizeDuration }}"
