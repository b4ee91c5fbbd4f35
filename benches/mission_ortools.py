#!/usr/bin/env python3
"""OR-Tools' routing on the instances benches/mission_ortools.rs writes, on the same travel times.

Every drone is a vehicle from its base and back; a leg i -> j costs factor * leg + the dwell at
i (a point); a route's time is capped by the drone's usable endurance (one trip per drone); the
objective is the makespan (global span cost) plus the total time. 30 s of guided local search.
Prints our makespan, OR-Tools', and their ratio.
Usage: mission_ortools.py [DIR] [SECONDS] [FIRST_SOLUTION] [NAME_FILTER]
(FIRST_SOLUTION: an OR-Tools FirstSolutionStrategy name, default PATH_CHEAPEST_ARC)
"""
import json
import pathlib
import sys

from ortools.constraint_solver import pywrapcp, routing_enums_pb2

SCALE = 1000.0


def solve(inst, seconds, first):
    n, nd = inst["n"], inst["drones"]
    f, dwell = inst["factor"], inst["dwell_s"]
    base, legs = inst["base_leg_s"], inst["leg_s"]
    nodes = n + nd
    starts = [n + d for d in range(nd)]
    man = pywrapcp.RoutingIndexManager(nodes, nd, starts, starts)
    routing = pywrapcp.RoutingModel(man)

    def cost(d, a, b):
        if a >= n and b >= n:
            return 0.0
        if a >= n:
            return f * base[d][b]
        if b >= n:
            return f * base[d][a] + dwell
        return f * legs[d][a * n + b] + dwell

    # One matrix per vehicle (a vehicle may only use its own base), evaluated in C++.
    callbacks = []
    for d in range(nd):
        matrix = []
        for a in range(nodes):
            row = []
            for b in range(nodes):
                if (a >= n and a != n + d) or (b >= n and b != n + d):
                    row.append(10**9)
                else:
                    row.append(int(round(SCALE * cost(d, a, b))))
            matrix.append(row)
        callbacks.append(routing.RegisterTransitMatrix(matrix))
    for d in range(nd):
        routing.SetArcCostEvaluatorOfVehicle(callbacks[d], d)
    caps = [int(SCALE * u) for u in inst["usable_s"]]
    routing.AddDimensionWithVehicleTransitAndCapacity(callbacks, 0, caps, True, "time")
    routing.GetDimensionOrDie("time").SetGlobalSpanCostCoefficient(100)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = getattr(routing_enums_pb2.FirstSolutionStrategy, first)
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH)
    params.time_limit.seconds = seconds
    sol = routing.SolveWithParameters(params)
    if sol is None:
        return None
    spans = []
    for d in range(nd):
        i = routing.Start(d)
        route = []
        while not routing.IsEnd(i):
            node = man.IndexToNode(i)
            if node < n:
                route.append(node)
            i = sol.Value(routing.NextVar(i))
        spans.append(trip_cost(inst, d, route))
    return max(spans), sum(spans)


def trip_cost(inst, d, route):
    if not route:
        return 0.0
    n, f = inst["n"], inst["factor"]
    base, legs = inst["base_leg_s"][d], inst["leg_s"][d]
    t = base[route[0]] + base[route[-1]]
    for a, b in zip(route, route[1:]):
        t += legs[a * n + b]
    return f * t + inst["dwell_s"] * len(route)


def ours(inst):
    spans = []
    for d, trips in enumerate(inst["ours"]["trips"]):
        c = [trip_cost(inst, d, t) for t in trips if t]
        spans.append(sum(c) + inst["swap_s"][d] * max(len(c) - 1, 0))
    return max(spans), sum(spans)


def main():
    folder = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "target/mission-ortools")
    seconds = int(sys.argv[2]) if len(sys.argv) > 2 else 30
    first = sys.argv[3] if len(sys.argv) > 3 else "PATH_CHEAPEST_ARC"
    only = sys.argv[4] if len(sys.argv) > 4 else ""
    print("| instance | points | drones | ours makespan s | OR-Tools makespan s | ours / OR-Tools |")
    print("| --- | --- | --- | --- | --- | --- |")
    for path in sorted(folder.glob("*.json")):
        if only not in path.name:
            continue
        inst = json.loads(path.read_text())
        om, _ = ours(inst)
        r = solve(inst, seconds, first)
        if r is None:
            print(f"| {inst['name']} | {inst['n']} | {inst['drones']} | {om:.1f} | none | |")
            continue
        print(f"| {inst['name']} | {inst['n']} | {inst['drones']} | {om:.1f} | {r[0]:.1f} "
              f"| {om / r[0]:.3f} |", flush=True)


if __name__ == "__main__":
    main()
