//! FMI 2.0 co-simulation export of the stopgo kernel (filled by the FMU issue).
