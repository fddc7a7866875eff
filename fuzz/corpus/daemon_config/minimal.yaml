sensor_model: sensor.yaml
network: {port: 0}
camera: {backend: sim}
