#!/usr/bin/env python3
"""Writes jz20-2-weather.csv: a SYNTHETIC mid-winter weather series for the JZ20-2 column scene.

The paper used the weather measured on the JZ20-2 platform from 2000-01-24 08:40 Beijing time;
those measurements are not available to us. This series is a plausible stand-in, not data:
- air temperature: -5.5 °C mean, diurnal amplitude 5 °C peaking at 14:00 Beijing time (06:00 UTC),
  cooling by 1 °C over the two days (Liaodong Bay in late January: nights to -12 °C, days near 0 °C);
- 10 m wind: 6 m/s with ±2 m/s over the day (north-westerly winter monsoon);
- specific humidity: 80 % of saturation over ice at the air temperature (CICE formula);
- cloud: 0.3 (the paper's 3 tenths).
Shortwave and longwave are left to the model's parameterisations (the columns are omitted).
Run: python3 scenes/jz20-2-weather.py > scenes/jz20-2-weather.csv
"""
import math

START = 948672000  # 2000-01-24T00:00:00Z
print("# SYNTHETIC weather for the JZ20-2 column scene (see jz20-2-weather.py); not measurements.")
print("# Temperatures in K, wind in m/s, specific humidity in kg/kg, cloud as a fraction.")
print("time,wind_m_s,t_air_k,q_air_kg_kg,cloud_fraction")
for hour in range(0, 50):
    t = START + 3600 * hour
    utc = hour % 24
    t_air_c = -5.5 + 5.0 * math.cos(2 * math.pi * (utc - 6) / 24) - hour / 48.0
    wind = 6.0 + 2.0 * math.sin(2 * math.pi * (utc - 3) / 24)
    q_sat = 1.16378e7 / 1.29 * math.exp(-5897.8 / (t_air_c + 273.15))
    days = t // 86400
    y, doy = 2000, days - 10957  # 10957 days from 1970-01-01 to 2000-01-01
    stamp = f"2000-01-{1 + doy:02d}T{utc:02d}:00:00Z"
    print(f"{stamp},{wind:.2f},{t_air_c + 273.15:.2f},{0.8 * q_sat:.6f},0.3")
