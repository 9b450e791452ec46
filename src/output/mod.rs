//! Outputs: VTK/PVD snapshots, UGRID NetCDF time series, gauges, maximum and arrival maps.
