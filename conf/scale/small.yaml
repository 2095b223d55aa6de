# scale=small: a CPU-sized run (minutes per stage on 2 cores), same code as paper.
name: small
episodes: {MR: 30, RP: 20, ME: 10, MIX-EPI: 20}
window: {past: 4, future: 4}
