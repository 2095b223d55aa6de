# scale=smoke: seconds, for tests; numbers mean nothing.
name: smoke
episodes: {MR: 3, RP: 2, ME: 2, MIX-EPI: 2}
window: {past: 2, future: 2}
