# As studies/route.yml, but SUMO is not told the ego's route (its route stays the ego's
# current edge, as before 2026-12-24): SUMO's vehicles do not see it coming. The
# comparison arm of studies/benchmark_ego_route.sh.
route: {enabled: true, in_sumo: false}
