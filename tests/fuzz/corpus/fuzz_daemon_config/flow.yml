backend: sim
sim: {scenario: fast, prerender_frames: 30}
stream: {destination: "239.1.2.3:9870"}
