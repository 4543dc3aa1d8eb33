maghead_add_benchmark(sim SOURCES bench_sim.cpp LIBS maghead_core)
