name: arm
joints:
  - name: shoulder
    uv: [3, 0]
  - name: elbow
    parent: shoulder
    uv: [3, 8]
  - { name: wrist, parent: elbow, pixel: [712.5, 430] }
