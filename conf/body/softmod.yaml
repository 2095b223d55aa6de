# Soft Modularization body for actors and critics (appendix B.3, Table 2).
_target_: srtd_torchrl.modules.SoftModularBody
_partial_: true
layers: 3                        # Table 2: modular layers
modules: 4                       # Table 2: modules per layer
hidden: 256                      # Table 2: module hidden units
representation: 256              # Table 2: representation size
