<?xml version="1.0"?>
<package format="2">
  <name>drake_imit_models</name>
  <version>0.1.0</version>
  <description>
    Robot (Fujitsu HOAP-2 torso and arms) and human demonstrator arm models for
    drake-imit, loadable as package://drake_imit_models/FILE.urdf.
  </description>
  <maintainer email="drake-imit@example.invalid">drake-imit</maintainer>
  <license>BSD-3-Clause</license>
</package>
