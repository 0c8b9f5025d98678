"""Demonstrations from people: the controls a person drives the Fetch arm with, and a scripted
demonstrator that acts only through them (the stand-in for human demonstrations in
experiments). Imports envs, data and render; imported by dgail.recording (which records
with the scripted demonstrator), never by trainers."""
