# LuGre observer-based compensation of Canudas de Wit, Olsson, Astrom & Lischinsky (1995):
# u = m x''r + sigma0 z^ + sigma1 z^' + sigma2 x' + k1 r, z^' = x' - sigma0 |x'| z^ / g(x') + k_o r.
# The model (mass, friction.*) is the identified axis: add identify's identified.yaml.
controller:
  ros__parameters:
    law: lugre_observer
    observer:
      gain: 0.1
    k1: 10.0
    u_max: 100.0       # N, the axis's peak force (see case3.yaml)
