joints:
  shoulder: [0, 1400, 0]
  elbow: [0, 1100, 0]
  wrist: [0, 850, 40]
register: [shoulder, elbow, wrist]
scale: [elbow, wrist]
